// A configured controller of a method, on the heap: the method table's one
// factory (control/controllers.hpp build_controller) behind a name. Apart
// from methods.hpp so that headers naming methods and their parameters do
// not pull in <memory> (issue 26 item 4); defined in src/sim/make_controller.hpp.
#pragma once
#include <memory>
#include <string>

#include "krbms/sim/methods.hpp"

namespace krbms {

/// Builds a controller; throws InputError when the configuration check fails
/// and UsageError for an unknown method or one built by simulate() (the oracle).
template <class S>
std::unique_ptr<Controller<S>> make_controller(const std::string& method, const EcmModel<S>& model,
                                               const ChargeContext<S>& ctx, const MethodParams<S>& params);

}  // namespace krbms
