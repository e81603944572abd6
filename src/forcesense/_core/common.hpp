// What the compiled cores share.
#pragma once

#include <algorithm>

// The threads of a parallel loop over n samples: at most `threads`, and one per 512 samples
// at least (a small batch does not pay for waking a team, which on a loaded machine can cost a
// scheduler time slice).
inline int team(int threads, long long n) {
  const long long most = std::max(1LL, n / 512);
  return static_cast<int>(std::max(1LL, std::min<long long>(threads, most)));
}
