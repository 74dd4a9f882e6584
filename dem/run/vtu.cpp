#include "dem/run/vtu.hpp"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <stdexcept>

namespace enduring::dem {

namespace {

struct Gather : ContactObserver {
  double now = 0.0;
  std::vector<std::pair<std::size_t, std::size_t>> pairs;
  std::vector<double> age, fn;
  std::vector<double> age_sum;
  std::vector<int> count;
  void sample(const ContactSample& c) override {
    pairs.emplace_back(c.i, c.j);
    const double a = now - c.birth_time;
    age.push_back(a);
    fn.push_back(c.fn_total);
    age_sum[c.i] += a;
    age_sum[c.j] += a;
    ++count[c.i];
    ++count[c.j];
  }
};

void finish(const std::string& part, const std::string& file) {
  std::filesystem::rename(part, file);
}

} // namespace

void write_vtu(const std::string& file, const Simulation& sim) {
  const System& s = sim.system();
  Gather g;
  g.now = sim.time();
  g.age_sum.assign(s.size(), 0.0);
  g.count.assign(s.size(), 0);
  sim.sample_contacts(g);
  // A contact across a periodic boundary would be drawn through the box: draw only those whose
  // minimum image is the direct difference of the wrapped positions.
  std::vector<std::size_t> drawn;
  for (std::size_t k = 0; k < g.pairs.size(); ++k) {
    const auto [i, j] = g.pairs[k];
    const Vec3 d = s.position[j] - s.position[i];
    if ((s.box.minimum_image(d) - d).norm() < 1e-9)
      drawn.push_back(k);
  }
  const std::string part = file + ".part";
  std::ofstream o(part);
  if (!o)
    throw std::runtime_error("cannot write " + part);
  o << std::setprecision(9);
  o << "<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\">\n"
    << "<UnstructuredGrid>\n<FieldData><DataArray type=\"Float64\" Name=\"TIME\" "
       "NumberOfTuples=\"1\" format=\"ascii\">"
    << sim.time() << "</DataArray></FieldData>\n"
    << "<Piece NumberOfPoints=\"" << s.size() << "\" NumberOfCells=\"" << drawn.size() << "\">\n"
    << "<Points><DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (const auto& x : s.position)
    o << x.x() << ' ' << x.y() << ' ' << x.z() << '\n';
  o << "</DataArray></Points>\n<PointData Scalars=\"radius\">\n"
    << "<DataArray type=\"Float64\" Name=\"radius\" format=\"ascii\">\n";
  for (double r : s.radius)
    o << r << '\n';
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"peculiar_velocity\" "
       "NumberOfComponents=\"3\" format=\"ascii\">\n";
  for (const auto& u : s.velocity)
    o << u.x() << ' ' << u.y() << ' ' << u.z() << '\n';
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"spin\" NumberOfComponents=\"3\" "
       "format=\"ascii\">\n";
  for (const auto& w : s.spin)
    o << w.x() << ' ' << w.y() << ' ' << w.z() << '\n';
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"mean_contact_age\" format=\"ascii\">\n";
  for (std::size_t i = 0; i < s.size(); ++i)
    o << (g.count[i] ? g.age_sum[i] / g.count[i] : 0.0) << '\n';
  o << "</DataArray>\n<DataArray type=\"Int32\" Name=\"contacts\" format=\"ascii\">\n";
  for (int c : g.count)
    o << c << '\n';
  o << "</DataArray>\n</PointData>\n<CellData Scalars=\"contact_age\">\n"
    << "<DataArray type=\"Float64\" Name=\"contact_age\" format=\"ascii\">\n";
  for (auto k : drawn)
    o << g.age[k] << '\n';
  o << "</DataArray>\n<DataArray type=\"Float64\" Name=\"normal_force\" format=\"ascii\">\n";
  for (auto k : drawn)
    o << g.fn[k] << '\n';
  o << "</DataArray>\n</CellData>\n<Cells>\n"
    << "<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">\n";
  for (auto k : drawn)
    o << g.pairs[k].first << ' ' << g.pairs[k].second << '\n';
  o << "</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">\n";
  for (std::size_t k = 0; k < drawn.size(); ++k)
    o << 2 * (k + 1) << '\n';
  o << "</DataArray>\n<DataArray type=\"UInt8\" Name=\"types\" format=\"ascii\">\n";
  for (std::size_t k = 0; k < drawn.size(); ++k)
    o << "3\n"; // VTK_LINE
  o << "</DataArray>\n</Cells>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n";
  o.close();
  finish(part, file);
}

void write_pvd(const std::string& file,
               const std::vector<std::pair<double, std::string>>& entries) {
  const std::string part = file + ".part";
  std::ofstream o(part);
  o << std::setprecision(12)
    << "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\">\n<Collection>\n";
  for (const auto& [t, f] : entries)
    o << "  <DataSet timestep=\"" << t << "\" group=\"\" part=\"0\" file=\"" << f << "\"/>\n";
  o << "</Collection>\n</VTKFile>\n";
  o.close();
  finish(part, file);
}

} // namespace enduring::dem
