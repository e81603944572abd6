// What the compiled cores share.
#pragma once

#include <pinocchio/multibody.hpp>
#include <pinocchio/serialization.hpp>

#include <algorithm>
#include <mutex>
#include <string>
#include <unordered_map>

// The threads of a parallel loop over n samples: at most `threads`, and one per 512 samples
// at least (a small batch does not pay for waking a team, which on a loaded machine can cost a
// scheduler time slice).
inline int team(int threads, long long n) {
  const long long most = std::max(1LL, n / 512);
  return static_cast<int>(std::max(1LL, std::min<long long>(threads, most)));
}

// The model of Pinocchio's text serialization `text` (Model::saveToString). Parsing costs
// about 0.4 ms for a 7-joint arm, and every compiled part of a monitor gets the same text: the
// last few parsed are kept, so a new part copies its model instead of parsing it again.
inline pinocchio::Model parsed_model(const std::string &text) {
  static std::mutex lock;
  static std::unordered_map<std::string, pinocchio::Model> seen;
  const std::lock_guard<std::mutex> hold(lock);
  const auto it = seen.find(text);
  if (it != seen.end()) return it->second;
  pinocchio::Model model;
  model.loadFromString(text);
  if (seen.size() >= 8) seen.clear();
  seen.emplace(text, model);
  return model;
}
