// make_controller<float> (see make_controller.hpp).
#include "make_controller.hpp"

#include <memory>

namespace krbms {

template std::unique_ptr<Controller<float>> make_controller<float>(const std::string&, const EcmModel<float>&,
                                                                   const ChargeContext<float>&,
                                                                   const MethodParams<float>&);

}  // namespace krbms
