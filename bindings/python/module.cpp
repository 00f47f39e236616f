// Python bindings of krbms (issue 9): the module `krbms` over the library,
// one file per bound class or topic (the list is in common.hpp). Guide: docs/python.md.
//
// - Values (Cell, Scenario, EcmModel, ChargeContext, Measurement) are
//   immutable copies of the C++ structs; replace(**fields) gives a validated copy.
// - simulate() runs the library's closed loop (krbms::simulate). A Python
//   controller runs inside that same loop through SimRequest::controller, so a
//   Python K-only sees exactly the readings the built-in K-only sees.
// - Library errors keep their messages (the text the CLI prints after
//   "krbms: "): InputError and UsageError become krbms.InputError /
//   krbms.UsageError (both ValueError); a failing Python controller becomes
//   krbms.ControllerError (RuntimeError), chained to the original exception.
#include "common.hpp"

#ifndef KRBMS_VERSION
#define KRBMS_VERSION "0.0.0"
#endif

PYBIND11_MODULE(krbms, m) {
  m.doc() =
      "krbms: lithium-ion charging control under model mismatch (K-R, Pasupuleti 2026).\n\n"
      "The 2-RC Thevenin digital twin, its sensors and controllers (CC-CV, MPC, K-only,\n"
      "K-R and variants, K-OF, oracle), one closed-loop charge (simulate), the Monte-Carlo\n"
      "grid (grid), Python controllers in the same loop, and a steppable Plant.\n"
      "Guide: docs/python.md. Same seed -> bit-identical results.";
  m.attr("__version__") = KRBMS_VERSION;
  krbms_py::intern_step_keys();

  // In this order: a signature names a class bound before it (believed_model()
  // returns a krbms.EcmModel, not the C++ type).
  krbms_py::bind_errors(m);
  krbms_py::bind_functions(m);
  krbms_py::bind_cell(m);
  krbms_py::bind_schema(m);
  krbms_py::bind_params(m);
  krbms_py::bind_scenario(m);
  krbms_py::bind_model(m);
  krbms_py::bind_measurement(m);
  krbms_py::bind_simulate(m);
  krbms_py::bind_controller(m);
  krbms_py::bind_plant(m);
  krbms_py::bind_grid(m);
  krbms_py::bind_protocol(m);
  krbms_py::bind_results(m);
  for (const char* cls : {"Cell", "Scenario", "EcmModel", "ChargeContext", "Measurement", "SimResult", "Controller",
                          "Plant", "GridResult", "Protocol", "ProtocolResult"})
    krbms_py::guard_new(m.attr(cls));
}
