// Must not compile: FreeMo given the rhythmic branch where the pose-mode branch goes.
#include "model_roles.hpp"

int main() { return static_cast<int>(sizeof(cf::fm::FreeMo<cf::Rhythm, cf::Rhythm>)); }
