// The contact tests' KDL reference is the host library's adapter (nldo_kdl_contact,
// host_sim/kdl_contact/): one copy of the KDL chain and estimator wrapper for the tests and the
// contact study.
#pragma once

#include "nldo_sim/kdl_contact.hpp"

namespace nldo::test {
using KdlContactReference = sim::KdlContact;
}  // namespace nldo::test
