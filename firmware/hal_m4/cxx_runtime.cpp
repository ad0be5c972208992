// The few C++ runtime hooks the image needs without libstdc++'s: the logic never allocates, so the deleting
// destructors of its virtual classes must never run (they would only on `delete`).
#include <stddef.h>

extern "C" void Default_Handler();
void operator delete(void*) noexcept { Default_Handler(); }
void operator delete(void*, size_t) noexcept { Default_Handler(); }
extern "C" void __cxa_pure_virtual() { Default_Handler(); }
// Static objects are never destroyed (main() does not return): their destructors are not registered.
extern "C" {
void* __dso_handle = nullptr;
int __cxa_atexit(void (*)(void*), void*, void*) { return 0; }
}
