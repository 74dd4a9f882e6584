// `enduring bench dem`: the dense-shear DEM benchmark against LAMMPS (issue #3).
#pragma once

#include <string>
#include <vector>

namespace enduring::bench {

int bench_dem_main(const std::vector<std::string>& args);

} // namespace enduring::bench
