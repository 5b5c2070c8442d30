// The PRNG: deterministic for a seed, independent across seeds, statistically sane.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "stereonav/math/prng.hpp"

using stereonav::Prng;

TEST(Prng, SameSeedSameBits) {
  Prng a(123), b(123), c(124);
  int differ = 0;
  for (int i = 0; i < 1000; ++i) {
    const std::uint64_t x = a.next();
    EXPECT_EQ(x, b.next());
    differ += (x != c.next());
  }
  EXPECT_GT(differ, 990);
}

TEST(Prng, KnownFirstOutputs) {
  // Against an independent transcription of xoshiro256** with SplitMix64 seeding (Python, big
  // integers), seed 0: pins the generator, so a change of algorithm cannot pass unnoticed.
  Prng a(0);
  EXPECT_EQ(a.next(), 0x99ec5f36cb75f2b4ull);
  EXPECT_EQ(a.next(), 0xbf6e1f784956452aull);
  EXPECT_EQ(a.next(), 0x1a5f849d4933e6e0ull);
}

TEST(Prng, UniformMomentsAndNormal) {
  Prng r(9);
  const int n = 200000;
  double m = 0, m2 = 0, g = 0, g2 = 0;
  for (int i = 0; i < n; ++i) {
    const double u = r.uniform<double>();
    ASSERT_GE(u, 0.0);
    ASSERT_LT(u, 1.0);
    m += u;
    m2 += u * u;
    const double z = r.normal<double>();
    g += z;
    g2 += z * z;
  }
  m /= n; m2 /= n; g /= n; g2 /= n;
  EXPECT_NEAR(m, 0.5, 4 * std::sqrt(1.0 / 12 / n));
  EXPECT_NEAR(m2 - m * m, 1.0 / 12, 2e-3);
  EXPECT_NEAR(g, 0.0, 4 / std::sqrt(double(n)));
  EXPECT_NEAR(g2, 1.0, 0.02);
}

TEST(Prng, SampleDistinct) {
  Prng r(10);
  std::uint32_t scratch[50], out[5];
  int hist[50] = {0};
  for (int t = 0; t < 20000; ++t) {
    r.sample_distinct(scratch, 50, 5, out);
    for (int i = 0; i < 5; ++i) {
      ASSERT_LT(out[i], 50u);
      for (int j = 0; j < i; ++j) ASSERT_NE(out[i], out[j]);
      hist[out[i]]++;
    }
  }
  for (int k = 0; k < 50; ++k) EXPECT_NEAR(hist[k], 2000, 200);  // 100000 draws / 50 bins
}

// The identity-keeping variant draws what sample_distinct draws from the same generator state
// and leaves its buffer the identity permutation (the RANSAC loop relies on both).
TEST(Prng, SampleDistinctFromIdentityDrawsTheSameAndRestores) {
  for (std::size_t count : {3u, 4u, 7u, 50u, 256u}) {
    for (std::size_t n : {1u, 3u, 5u}) {
      if (n > count) continue;
      Prng a(77 + count), b(77 + count);
      std::uint32_t sa[256], sb[256], oa[8], ob[8];
      for (std::size_t k = 0; k < count; ++k) sb[k] = static_cast<std::uint32_t>(k);
      for (int t = 0; t < 500; ++t) {
        a.sample_distinct(sa, count, n, oa);
        b.sample_distinct_from_identity<8>(sb, count, n, ob);
        for (std::size_t i = 0; i < n; ++i) ASSERT_EQ(oa[i], ob[i]) << count << " " << n << " " << t;
        for (std::size_t k = 0; k < count; ++k) ASSERT_EQ(sb[k], k);
      }
      EXPECT_EQ(a.next(), b.next());  // the same number of draws from the generator
    }
  }
}
