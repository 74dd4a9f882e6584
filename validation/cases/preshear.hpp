// The shared pre-shear: the cases that start from a sheared state (07 shear stop, 08
// oscillatory shear, 10 slow relaxation, and 09/11 through them) branch from states of one
// steady-shear ensemble per tier (validation/cases/shared/preshear_TIER.prm: replicas over MPI
// ranks, each writing its state at several times, Output/State times, >= 10 tau_g apart), a
// shared run of support.hpp: run once, reused while its input, the program and the tier are
// unchanged, and locked so that concurrent cases (validate --jobs) wait for the one that runs it.
//
// Each (replica, state time) is one branch: a branched run has one MPI rank per branch, so its
// ensemble averages over starting states, and the errors over branches include the
// state-to-state spread that a single end state per replica hides (issue #7).
#pragma once

#include "common/stress.hpp"
#include "validation/case.hpp"

#include <functional>
#include <string>
#include <vector>

namespace enduring::validation {

/// One starting state of the branched cases.
struct PreshearBranch {
  int replica = 0;   ///< the pre-shear replica (MPI rank) it comes from
  double time = 0.0; ///< when it was written (time sheared before the branch)
  std::string file;  ///< its state file (NAME.replicaR.stateK.h5)
};

struct Preshear {
  std::string run_file; ///< the merged ensemble run file
  /// Branch order: first the end state of every replica (so branch r < replicas is replica r at
  /// `duration`, as before the pre-shear had several states), then the earlier states, latest
  /// first.
  std::vector<PreshearBranch> branches;
  std::vector<std::string> states; ///< the branches' state files, in branch order
  double duration = 0.0;           ///< time sheared by each replica (its last state time)
  double rate = 0.0;               ///< its shear rate
  /// Independent trajectories (MPI ranks, oversubscribed beyond the cores like the branched
  /// runs), two states each in both tiers, so that the eight branches come from four
  /// trajectories (docs/validation.md, "The paper tier, third run": with two replicas of four
  /// states the jackknife over branches mixed correlated states, and case 10 lacked power).
  int replicas = 4;
  int size() const { return int(branches.size()); } ///< the number of branches
};

/// The tier's pre-shear (runs it if missing). State times are read from the .prm's
/// Output/State times; the last must equal the schedule's duration.
Preshear shared_preshear(const CaseContext& ctx);

/// "a,b,..." from the branches' state files: the Particles/State file entry of a branch run
/// (one state per MPI rank, so such a run has pre.size() ranks).
std::string state_list(const Preshear& p);

/// Branch b's stress history with the branch moment at t = 0: the pre-shear replica's samples
/// from `before` time units before the branch (negative times), then the branch run's replica b
/// (`branch_run` is its merged file).
std::vector<StressSample> branch_history(const Preshear& p, const std::string& branch_run, int b,
                                         double before);

/// The sample-by-sample mean of several histories over the samples they share (the histories
/// of one branched run: same time step and sample interval, so sample i is at the same time in
/// each up to round-off; times are the first history's). `use[b]` false leaves history b out
/// (the delete-one jackknife); empty `use` takes all.
std::vector<StressSample> mean_history(const std::vector<std::vector<StressSample>>& h,
                                       const std::vector<bool>& use = {});

/// Delete-one jackknife over n branches of a statistic f(use) of the branches marked in use:
/// value f(all), error sqrt((n-1)/n sum_b (f(all but b) - mean)^2). For a mean of per-branch
/// values this is the standard error of the mean; for ratios and fits of the ensemble-mean
/// history it propagates the branch-to-branch (state-to-state) spread.
Measurement branch_jackknife(int n, const std::function<double(const std::vector<bool>&)>& f);

} // namespace enduring::validation
