// The single link's built-in laws (docs/plants.md):
//
//   "classical"  tau = -kp e - kd de, F = -ks y_t(L)        (the energy-based boundary law)
//   "pd"         tau = -kp e - kd de, F = 0                 (the hub PD alone)
//   "adaptive"   tau as "classical", F = -ka m_hat y_t(L), with m_hat from the tip balance
//                m y_tt(L) = EI w'''(L) + F by a normalised gradient on filtered signals (oracle-free)
#pragma once

#include <vector>

#include "flexarm/control/controller.hpp"

namespace flexarm {
namespace single_link {

std::vector<LawInfo> laws();

}  // namespace single_link
}  // namespace flexarm
