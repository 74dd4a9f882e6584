// Error estimates for statistics accumulated in blocks: each accumulator keeps its raw sums per
// block (time blocks of one run; replicas merged block by block), every derived quantity is a
// function of the summed blocks, and its standard error is the delete-one-block jackknife
//   se^2 = (B-1)/B sum_b (f(total - block_b) - mean_b f(total - block_b))^2,
// which for a ratio of sums reduces to the usual ratio-estimator error. Intervals use Student's
// t with B-1 degrees of freedom.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

namespace enduring::dem::stats {

/// Quantile of Student's t distribution with dof degrees of freedom at probability p in (0, 1):
/// exact for dof 1 and 2, Abramowitz & Stegun 26.7.5 (4 terms; 0.1% at dof 3) otherwise.
double student_t_quantile(double p, int dof);

/// Jackknife over B blocks of raw sums (each block a vector of the same length). f maps summed
/// raw sums to derived values; returns the standard error of each derived value (NaN if B < 2
/// or if a leave-one-out value is not finite while the full one is).
std::vector<double>
jackknife_errors(const std::vector<std::vector<double>>& blocks,
                 const std::function<std::vector<double>(const std::vector<double>&)>& f);

} // namespace enduring::dem::stats
