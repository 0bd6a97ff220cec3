// Built against the install tree when pig::env was installed: proves its include path and link line.
#include <pig/env/env.hpp>

int main() { return 0; }
