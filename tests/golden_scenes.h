// The golden-image scenes: shared by tests/test_golden.cpp and scripts/update-golden (via
// `render`), so both render exactly the same thing.
#pragma once
// name, input, tf preset, orbit, shading
#define HPV_GOLDEN_SCENES(X)                                                          \
  X(marschner_lobb, "synthetic:marschner-lobb?n=64", "default", "30,20", true)        \
  X(shepp_logan, "synthetic:shepp-logan?n=64", "cool-warm", "-40,35", false)
