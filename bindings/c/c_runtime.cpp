// libkrbms_core_c.a: lets a C program link libkrbms_core.a with a C compiler
// and no -lstdc++ (krbms-core.pc lists it after -lkrbms_core; README "Install and use as a library").
//
// The core needs one symbol from the C++ runtime: `operator delete(void*,
// std::size_t)`, named by the deleting destructors in the controllers'
// vtables (the core never deletes: controllers live in the caller's
// storage; examples/firmware/check_symbols.cmake checks that nothing else
// is needed). This defines it as libstdc++ does -- forward to the unsized
// `operator delete(void*)` (libstdc++-v3/libsupc++/del_ops.cc) -- so in a C++
// program, where the unsized one exists (libstdc++'s or the program's own
// replacement), nothing changes. The unsized one is a weak reference; in a
// C program it is absent, and the never-taken path calls free(), which is
// what libstdc++'s unsized delete does (del_op.cc).
#include <cstddef>
#include <cstdlib>

// `void operator delete(void*) noexcept` by its Itanium-ABI name, weak.
extern "C" void krbms_cxx_unsized_delete(void* p) noexcept __asm__("_ZdlPv") __attribute__((weak));

// GCC warns that a program defining the sized delete should define the unsized
// one too; here the unsized one must stay the C++ program's (or libstdc++'s).
#pragma GCC diagnostic ignored "-Wsized-deallocation"
void operator delete(void* p, std::size_t) noexcept {
  if (krbms_cxx_unsized_delete) {
    krbms_cxx_unsized_delete(p);
  } else {
    std::free(p);
  }
}
