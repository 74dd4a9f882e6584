// `enduring dem CASE.prm`: prepare, shear under the schedule, write the run file.
#pragma once

#include <string>
#include <vector>

namespace enduring::dem {

int dem_main(const std::vector<std::string>& args);

} // namespace enduring::dem
