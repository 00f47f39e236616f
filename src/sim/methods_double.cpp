// make_controller<double> (see make_controller.hpp).
#include "make_controller.hpp"

#include <memory>

namespace krbms {

template std::unique_ptr<Controller<double>> make_controller<double>(const std::string&, const EcmModel<double>&,
                                                                     const ChargeContext<double>&,
                                                                     const MethodParams<double>&);

}  // namespace krbms
