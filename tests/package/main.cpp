// Built against the install tree by the "package: consumer" test.
#include <cstdio>
#include <pig/pig.hpp>

int main() {
  pig::Rng rng(7);
  const double x = rng.uniform();
  if (!(x >= 0.0 && x < 1.0)) return 1;
  if (pig::symexp(pig::symlog(3.0)) < 2.999) return 1;
  std::printf("pig consumer ok (pig %d.%d.%d)\n", PIG_VERSION_MAJOR, PIG_VERSION_MINOR, PIG_VERSION_PATCH);
  return 0;
}
