#include <gtest/gtest.h>

#include "stab/element/element.hpp"

using namespace stab::element;

TEST(Geometry, UnitCornerVolume) {
    Corners x;
    x << 0, 1, 0, 0,
         0, 0, 1, 0,
         0, 0, 0, 1;
    EXPECT_NEAR(signed_volume(x), 1.0 / 6.0, 1e-15);
}
