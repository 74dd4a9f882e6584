#include "common/stress.hpp"

namespace enduring {

const char* const stress_sign_convention =
    "tension positive; sigma = contact + kinetic; contact = (1/V) sum f_(a<-b) (x) (x_b - x_a), "
    "each contact once; kinetic = -(1/V) sum m u (x) u over peculiar velocities; row index = "
    "force component, column index = branch component; p = -tr(sigma)/3";

namespace {
void row_major(const Mat3& m, double* out) {
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      out[3 * i + j] = m(i, j);
}
Mat3 from_row_major(const double* in) {
  Mat3 m;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      m(i, j) = in[3 * i + j];
  return m;
}
void write_attributes(const h5::Location& g, const std::string& units) {
  g.attr("sign_convention", stress_sign_convention);
  g.attr("units", units);
}
} // namespace

StressSeriesWriter::StressSeriesWriter(const h5::Location& file, const std::string& units) {
  h5::Location g = file.group("stress");
  write_attributes(g, units);
  time_ = g.series("time", {});
  contact_ = g.series("contact", {3, 3});
  kinetic_ = g.series("kinetic", {3, 3});
}

StressSeriesWriter StressSeriesWriter::reopen(const h5::Location& file) {
  h5::Location g = file.open_group("stress");
  StressSeriesWriter w;
  w.time_ = g.reopen_series("time");
  w.contact_ = g.reopen_series("contact");
  w.kinetic_ = g.reopen_series("kinetic");
  return w;
}

void StressSeriesWriter::append(const StressSample& s) {
  double buf[9];
  time_.append(&s.time);
  row_major(s.contact, buf);
  contact_.append(buf);
  row_major(s.kinetic, buf);
  kinetic_.append(buf);
}

void write_stress_series(const h5::Location& file, const std::vector<StressSample>& samples,
                         const std::string& units) {
  h5::Location g = file.group("stress");
  write_attributes(g, units);
  const hsize_t n = samples.size();
  std::vector<double> t(n), c(9 * n), k(9 * n);
  for (hsize_t i = 0; i < n; ++i) {
    t[i] = samples[i].time;
    row_major(samples[i].contact, &c[9 * i]);
    row_major(samples[i].kinetic, &k[9 * i]);
  }
  g.write("time", t);
  g.write("contact", c, {n, 3, 3});
  g.write("kinetic", k, {n, 3, 3});
}

std::vector<StressSample> read_stress_series(const h5::Location& file) {
  h5::Location g = file.open_group("stress");
  auto t = g.read<double>("time");
  auto c = g.read<double>("contact");
  auto k = g.read<double>("kinetic");
  if (c.size() != 9 * t.size() || k.size() != 9 * t.size())
    throw h5::Error("HDF5: /stress datasets have inconsistent lengths");
  std::vector<StressSample> out(t.size());
  for (std::size_t i = 0; i < t.size(); ++i) {
    out[i].time = t[i];
    out[i].contact = from_row_major(&c[9 * i]);
    out[i].kinetic = from_row_major(&k[9 * i]);
  }
  return out;
}

} // namespace enduring
