// Branch states: a run writes its engine state at chosen times (Output/State times) to
// NAME.stateK.h5; a later run starts from one (Particles/Preparation = state) with that moment
// as its t = 0 — particles, contacts with their springs and ages, forces and strain kept — so
// that a stop, an oscillation or perturbations can branch from one pre-shear, and replicas of an
// ensemble from states of it taken far apart (issue #7's paper tier).
#pragma once

#include "dem/run/checkpoint.hpp"

#include <string>

namespace enduring::dem {

/// NAME.h5 -> NAME.stateK.h5 (the K-th entry of Output/State times).
std::string state_file(const std::string& run_file, std::size_t k);

/// Writes the state of `sim` (a checkpoint file with the time, the strain and the contact
/// model as attributes, no driver plan and no statistics).
void write_state(const std::string& file, const std::string& resolved, const Simulation& sim,
                 const ContactConfig& contact);

struct BranchState {
  Simulation::Checkpoint checkpoint; ///< at t = 0: steps 0, births shifted, ledger cleared
  double strain = 0.0;               ///< accumulated strain of the state (Config::initial_strain)
  double time = 0.0;                 ///< the time the state was taken at, in its run
};

/// Reads a state for a run with contact model `contact` and kick seed `seed`. Throws
/// InputError (key Particles/State file) if the file is not a state or its contact model differs
/// (the stored springs and forces belong to that model).
BranchState read_state(const std::string& file, const ContactConfig& contact, std::uint64_t seed);

} // namespace enduring::dem
