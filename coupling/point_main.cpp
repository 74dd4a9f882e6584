// `enduring point LAW.prm SCHEDULE.prm [-o point.h5]` (wired into the CLI by the lead).
#include "common/error.hpp"
#include "common/hdf5.hpp"
#include "common/params.hpp"
#include "coupling/law_prm.hpp"
#include "coupling/point.hpp"

#include <iostream>

namespace enduring::law {

int point_main(const std::vector<std::string>& args) {
  try {
    std::vector<std::string> files;
    std::string output = "point.h5";
    for (std::size_t i = 0; i < args.size(); ++i) {
      if (args[i] == "-o" && i + 1 < args.size())
        output = args[++i];
      else
        files.push_back(args[i]);
    }
    if (files.size() != 2)
      throw InputError("usage: enduring point LAW.prm SCHEDULE.prm [-o point.h5]");
    params::Registry law_prm;
    declare(law_prm);
    law_prm.parse_file(files[0]);
    const Parameters p = read(law_prm);
    params::Registry schedule_prm;
    params::declare_schedule(schedule_prm, "steady(rate=0.1, duration=10)");
    schedule_prm.declare("Time step", "1e-3", params::Patterns::Double(0.0),
                         "Largest law step [time]; each segment is cut into equal steps.");
    schedule_prm.parse_file(files[1]);
    const Schedule schedule = params::read_schedule(schedule_prm);
    const auto samples = run_point(p, schedule, schedule_prm.get_double("Time step"));
    h5::File file = h5::File::create(output);
    write_stress_series(file, samples, "nondimensional (m=R=1)");
    file.attr("law_prm", law_prm.resolved());
    file.attr("schedule_prm", schedule_prm.resolved());
    file.commit();
  } catch (const InputError& e) {
    std::cerr << "enduring point: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const h5::Error& e) {
    std::cerr << "enduring point: " << e.what() << "\n";
    return exit_failure;
  }
  return exit_ok;
}

} // namespace enduring::law
