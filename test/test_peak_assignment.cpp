// Peak assignment by wavelength band, and the reference (tare) file.
#include "pbn/sensing/peak_assignment.hpp"

#include <cmath>
#include <fstream>
#include <utility>
#include <vector>

#include "pbn/random.hpp"
#include "pbn/sensing/forward_model.hpp"
#include "test_util.hpp"

namespace pbn {
namespace {

struct Fixture {
  SensorConfig cfg;
  PeakAssigner a;
  FbgForwardModel fwd;
  InterrogatorSample s;
  AssignedSample out;
  Fixture() {
    a.configure(cfg);
    fwd.configure(cfg, ReferenceWavelengths::nominal(cfg), {}, 1);
    fwd.sample([](double) { return ptf::Curvature(5.0, -2.0); }, Offsets::Constant(0.12), s);
  }
};

TEST(PeakAssignment, EveryPeakOfACleanSampleFindsItsGrating) {
  Fixture f;
  const SampleQuality q = f.a.assign(f.s, f.out);
  EXPECT_FALSE(q.rejected);
  EXPECT_EQ(q.peaks, 128);
  EXPECT_EQ(q.assigned, 128);
  EXPECT_EQ(q.missing + q.unassigned + q.out_of_band + q.duplicate, 0);
  // Channel k carries core k of all four fibers; fiber 2's grating 3 is near 1551.4 + 3 x 2.4.
  EXPECT_NEAR(f.out.nm[2][1][3], 1558.6, 0.5);
}

TEST(PeakAssignment, MissingPeaksLeaveTheirGratingsInvalidAndTheRestAssigned) {
  Fixture f;
  f.s.peak_count[0] -= 3;  // the three highest of channel 0 are lost (fiber 4's top gratings)
  const SampleQuality q = f.a.assign(f.s, f.out);
  EXPECT_EQ(q.assigned, 125);
  EXPECT_EQ(q.missing, 3);
  EXPECT_FALSE(f.out.valid[3][0][7]);
  EXPECT_TRUE(f.out.valid[3][1][7]);
}

TEST(PeakAssignment, BadWavelengthsAreDroppedWithACountedReason) {
  Fixture f;
  f.s.add_peak(1, std::nan(""));
  f.s.add_peak(1, -1550.0);
  f.s.add_peak(1, 0.0);
  f.s.add_peak(2, 1300.0);  // far out of every band
  f.s.add_peak(3, std::numeric_limits<double>::infinity());
  f.s.add_peak(0, f.s.peaks_nm[0][5]);  // duplicate (unsorted on purpose: it goes at the end)
  const SampleQuality q = f.a.assign(f.s, f.out);
  EXPECT_EQ(q.non_finite, 2);
  EXPECT_EQ(q.non_positive, 2);
  EXPECT_EQ(q.out_of_band, 1);
  EXPECT_EQ(q.duplicate, 1);
  EXPECT_EQ(q.assigned, 128);  // the good peaks still count
}

TEST(PeakAssignment, AnExtraPeakBetweenGratingsIsUnassignedAndTheNearerOfTwoWins) {
  Fixture f;
  f.a.assign(f.s, f.out);  // tracking: every grating's prediction is now its current peak
  const double g = f.s.peaks_nm[0][4];
  f.s.add_peak(0, g + 1.2);   // halfway to the next grating: beyond the window of both
  f.s.add_peak(0, g + 0.05);  // a second candidate for grating 4, farther than the true one
  const SampleQuality q = f.a.assign(f.s, f.out);
  EXPECT_EQ(q.assigned, 128);
  EXPECT_GE(q.unassigned, 2);
  EXPECT_EQ(q.conflicts, 1);
  EXPECT_DOUBLE_EQ(f.out.nm[0][0][4], g);
}

// The first pass takes a shortcut in a clean sample (as many usable peaks as gratings, each its own
// grating's). One more peak, out of band, sends the same sample through the full merge, and must
// change nothing but the two counts it adds to. The samples lie on a 1/256 nm grid, so that a
// peak can sit exactly halfway between two predictions (the merge moves up on a tie) or exactly
// at the window's edge (outside it); every channel is clean but for at most one such case.
TEST(PeakAssignment, ACleanSampleIsAssignedAsTheFullMergeWouldAssignIt) {
  SensorConfig cfg;
  cfg.assignment_window_nm = 1.0;  // on the grid: d == window is exact
  PeakAssigner shortcut, full;
  shortcut.configure(cfg);
  full.configure(cfg);
  const ReferenceWavelengths ref = ReferenceWavelengths::nominal(cfg);
  Rng rng(11);
  const auto grid = [](double nm) { return std::round(nm * 256.0) / 256.0; };
  const auto jitter = [&](double a) { return grid(a * (2.0 * rng.uniform() - 1.0)); };
  int cases[7] = {};
  for (int step = 0; step < 3000; ++step) {
    WavelengthTable pred{};
    InterrogatorSample s, s_full;
    s.channels = s_full.channels = cfg.cores;
    for (int c = 0; c < cfg.cores; ++c) {
      std::vector<double> peaks;  // by (fiber, grating): ascending, as the bands are
      std::vector<double*> p_of;
      for (int f = 0; f < cfg.fibers; ++f)
        for (int g = 0; g < cfg.gratings; ++g) {
          pred[f][c][g] = grid(ref.nm[f][c][g]) + jitter(0.2);
          peaks.push_back(pred[f][c][g] + jitter(0.2));
          p_of.push_back(&pred[f][c][g]);
        }
      const int n = static_cast<int>(peaks.size());
      const auto k = static_cast<std::size_t>(rng.uniform() * (n - 2)) + 1;  // a grating with both neighbours
      const int kind = static_cast<int>(rng.uniform() * 7);
      ++cases[kind];
      double& pk = *p_of[k];
      if (kind == 1) {  // peak k halfway between its prediction and the next one's: the merge moves up
        *p_of[k + 1] = pk + 1.0;
        peaks[k] = pk + 0.5;
      } else if (kind == 2) {  // halfway down to the one below (the merge keeps it): still k's
        *p_of[k - 1] = pk - 1.0;
        peaks[k - 1] = pk - 1.25;
        peaks[k] = pk - 0.5;
      } else if (kind == 3) {  // exactly one window away: outside it
        peaks[k] = pk + (rng.uniform() < 0.5 ? 1.0 : -1.0);
      } else if (kind == 4) {  // two peaks 2^-16 nm apart either side of halfway: the second is a duplicate
        *p_of[k - 1] = pk - 1.0;
        peaks[k - 1] = pk - 0.5 - 0x1p-16;
        peaks[k] = pk - 0.5;
      } else if (kind == 5) {  // out of order
        std::swap(peaks[k], peaks[k + 1]);
      } else if (kind == 6) {  // nearer to the one below, which has its own peak: a conflict
        *p_of[k - 1] = pk - 0.75;
        peaks[k - 1] = pk - 1.0;
        peaks[k] = pk - 0.5;
      }
      for (double nm : peaks) s.add_peak(c, nm), s_full.add_peak(c, nm);
      s_full.add_peak(c, 5000.0);  // beyond every band
    }
    AssignedSample a, b;
    const SampleQuality qa = shortcut.assign(s, a, &pred), qb = full.assign(s_full, b, &pred);
    ASSERT_EQ(qb.peaks, qa.peaks + cfg.cores);
    ASSERT_EQ(qb.out_of_band, qa.out_of_band + cfg.cores);
    ASSERT_EQ(qa.assigned, qb.assigned) << "step " << step;
    ASSERT_EQ(qa.missing, qb.missing);
    ASSERT_EQ(qa.unassigned, qb.unassigned);
    ASSERT_EQ(qa.conflicts, qb.conflicts);
    ASSERT_EQ(qa.duplicate, qb.duplicate);
    for (int f = 0; f < cfg.fibers; ++f)
      for (int c = 0; c < cfg.cores; ++c)
        for (int g = 0; g < cfg.gratings; ++g) {
          ASSERT_EQ(a.valid[f][c][g], b.valid[f][c][g]) << "step " << step << " fiber " << f << " core " << c << " grating " << g;
          if (a.valid[f][c][g]) {
            ASSERT_EQ(a.nm[f][c][g], b.nm[f][c][g]);
          }
        }
  }
  for (int kind = 0; kind < 7; ++kind) EXPECT_GT(cases[kind], 1000) << kind;  // every case, in many channels
}

// A straight needle's sample in which core 0's peak of fiber 0's grating 0 moved to `nm`.
InterrogatorSample straight_with_first_peak_at(const SensorConfig& cfg, double nm) {
  FbgForwardModel fwd;
  fwd.configure(cfg, ReferenceWavelengths::nominal(cfg), {}, 1);
  InterrogatorSample straight;
  fwd.sample([](double) { return ptf::Curvature::Zero(); }, Offsets::Constant(0.12), straight);
  const double g0 = ReferenceWavelengths::nominal(cfg).nm[0][0][0];
  InterrogatorSample s = straight;
  s.peak_count[0] = 0;
  for (int i = 0; i < straight.peak_count[0]; ++i) {
    const double p = straight.peaks_nm[0][static_cast<std::size_t>(i)];
    s.add_peak(0, std::abs(p - g0) < 0.5 ? nm : p);
  }
  return s;
}

TEST(PeakAssignment, AGratingEnteringTissueWhosePeakPassedItsNeighboursKeepsItsOwnPeakWithTheModelsUncertainty) {
  // The tip set enters tissue steered to a tight bend: its core 0 peak jumps 2.7 nm, past the
  // next grating's (2.4 nm away, still straight, outside the tissue). The model, with a gain 30 %
  // low, predicted 2.1 nm. Kept in predicted order, the two peaks swap; with the model's
  // uncertainty the certain neighbour keeps its peak and the entering grating takes the other.
  SensorConfig cfg;
  const ReferenceWavelengths ref = ReferenceWavelengths::nominal(cfg);
  const double g0 = ref.nm[0][0][0], g1 = ref.nm[0][0][1];
  ASSERT_NEAR(g1 - g0, 2.4, 1e-9);
  const InterrogatorSample s = straight_with_first_peak_at(cfg, g0 + 2.7);
  WavelengthTable predicted = ref.nm, uncertainty{};
  predicted[0][0][0] = g0 + 2.1;
  uncertainty[0][0][0] = 0.5 * 2.1;
  for (const bool with_uncertainty : {false, true}) {
    PeakAssigner a;
    a.configure(cfg);
    AssignedSample out;
    const SampleQuality q = a.assign(s, out, &predicted, with_uncertainty ? &uncertainty : nullptr);
    ASSERT_TRUE(out.valid[0][0][0] && out.valid[0][0][1]);
    EXPECT_EQ(q.assigned, 128);
    if (with_uncertainty) {
      EXPECT_NEAR(out.nm[0][0][0], g0 + 2.7, 1e-9);
      EXPECT_NEAR(out.nm[0][0][1], g1, 1e-9);
    } else {  // the order-keeping match swaps them: why the uncertainty exists
      EXPECT_NEAR(out.nm[0][0][0], g1, 1e-9);
      EXPECT_NEAR(out.nm[0][0][1], g0 + 2.7, 1e-9);
    }
  }
}

TEST(PeakAssignment, AGratingNearAnUncertainStepTakesEitherSidesPeakAtEverySample) {
  // A grating 50 um from a curvature step whose true position is uncertain: the two sides
  // predict wavelengths 2.6 nm apart. Its peak sits at the side the prediction did not choose,
  // sample after sample (the prediction does not jump). With the window widened at every sample
  // (a negative uncertainty) it is assigned each time; with the ordinary window, never.
  SensorConfig cfg;
  const ReferenceWavelengths ref = ReferenceWavelengths::nominal(cfg);
  const double g0 = ref.nm[0][0][0];
  const InterrogatorSample s = straight_with_first_peak_at(cfg, g0 - 1.3);  // this side of the step
  WavelengthTable predicted = ref.nm, spread{};
  predicted[0][0][0] = g0;  // the middle of the two sides, g0 - 1.3 and g0 + 1.3 nm
  spread[0][0][0] = -1.3;   // half their distance, at every sample
  for (const bool tolerant : {false, true}) {
    PeakAssigner a;
    a.configure(cfg);
    AssignedSample out;
    for (int k = 0; k < 3; ++k) {
      (void)a.assign(s, out, &predicted, tolerant ? &spread : nullptr);
      EXPECT_EQ(out.valid[0][0][0] != 0, tolerant) << "sample " << k;
      if (tolerant) {
        EXPECT_NEAR(out.nm[0][0][0], g0 - 1.3, 1e-9);
      }
    }
  }
}

TEST(PeakAssignment, WrongChannelCountRejectsTheWholeSample) {
  Fixture f;
  f.s.channels = 3;
  const SampleQuality q = f.a.assign(f.s, f.out);
  EXPECT_TRUE(q.rejected);
  EXPECT_EQ(q.assigned, 0);
}

TEST(PeakAssignment, TrackingFollowsAStrainLargerThanHalfTheGratingSpacing) {
  // 60 1/m bends a core by kappa d = 2.2e-3 strain: about 2.5 nm, more than the 1.2 nm to the
  // next grating. Ramping the curvature up keeps each grating matched to its own peak.
  SensorConfig cfg;
  PeakAssigner a;
  a.configure(cfg);
  FbgForwardModel fwd;
  fwd.configure(cfg, ReferenceWavelengths::nominal(cfg), {}, 1);
  InterrogatorSample s;
  AssignedSample out;
  SampleQuality q;
  for (int k = 0; k <= 60; ++k) {
    fwd.sample([k](double) { return ptf::Curvature(1.0 * k, 0.0); }, Offsets::Constant(0.12), s);
    q = a.assign(s, out);
  }
  EXPECT_EQ(q.assigned, 128);
  EXPECT_EQ(q.conflicts, 0);
}

TEST(ReferenceWavelengths, TareAveragesAStraightNeedleAndRoundTripsThroughAFile) {
  SensorConfig cfg;
  ReferenceWavelengths truth = ReferenceWavelengths::nominal(cfg);
  truth.nm[1][2][5] += 0.3;
  FbgNoiseConfig noise;
  noise.wavelength_noise_pm = 2.0;
  FbgForwardModel fwd;
  fwd.configure(cfg, truth, noise, 3);
  PeakAssigner a;
  a.configure(cfg);
  a.begin_tare();
  InterrogatorSample s;
  for (int k = 0; k < 200; ++k) {
    fwd.sample([](double) { return ptf::Curvature::Zero(); }, Offsets::Constant(-1.0), s);
    a.add_tare_sample(s);
  }
  const TareResult tare = a.finish_tare();
  EXPECT_EQ(tare.unseen_gratings, 0);
  const ReferenceWavelengths& ref = tare.reference;
  EXPECT_NEAR(ref.nm[1][2][5], truth.nm[1][2][5], 0.5e-3);  // 2 pm / sqrt(200)
  const std::string file = ::testing::TempDir() + "/pbn_ref.csv";
  ref.save(file, cfg);
  const ReferenceWavelengths back = ReferenceWavelengths::load(file, cfg);
  EXPECT_NEAR(back.nm[1][2][5], ref.nm[1][2][5], 1e-9);
}

TEST(ReferenceWavelengths, ATareWithADeadCoreReportsItAndKeepsItsOldReference) {
  SensorConfig cfg;
  FbgNoiseConfig noise;
  noise.dead_core = {-1, 2, -1, -1};
  FbgForwardModel fwd;
  fwd.configure(cfg, ReferenceWavelengths::nominal(cfg), noise, 3);
  PeakAssigner a;
  a.configure(cfg);
  a.begin_tare();
  InterrogatorSample s;
  for (int k = 0; k < 20; ++k) {
    fwd.sample([](double) { return ptf::Curvature::Zero(); }, Offsets::Constant(-1.0), s);
    a.add_tare_sample(s);
  }
  const TareResult r = a.finish_tare();
  EXPECT_EQ(r.unseen_gratings, 8);
  EXPECT_NE(r.report.find("fiber 1 core 2 grating 0: seen in 0 of 20"), std::string::npos) << r.report;
  EXPECT_DOUBLE_EQ(r.reference.nm[1][2][0], cfg.nominal_nm(1, 0));
  PeakAssigner empty;
  empty.configure(cfg);
  empty.begin_tare();
  EXPECT_THROW(empty.finish_tare(), std::runtime_error);
}

TEST(ReferenceWavelengths, ABadFileNamesTheLineAndTheField) {
  SensorConfig cfg;
  const std::string file = ::testing::TempDir() + "/pbn_ref_bad.csv";
  ReferenceWavelengths::nominal(cfg).save(file, cfg);
  {
    std::ofstream out(file, std::ios::app);
    out << "0,9,0,1513.0\n";
  }
  try {
    ReferenceWavelengths::load(file, cfg);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(":130: core must be in [0, 3]"), std::string::npos) << e.what();
  }
  {
    std::ofstream out(file);
    out << "fiber,core,grating,lambda_nm\n0,0,0,1513.0\n";
  }
  EXPECT_THROW(ReferenceWavelengths::load(file, cfg), std::runtime_error);  // incomplete
  EXPECT_THROW(ReferenceWavelengths::load(file + ".none", cfg), std::runtime_error);
}

TEST(SensorConfig, OverlappingBandsAndBadValuesAreRefused) {
  SensorConfig cfg;
  cfg.fiber[1].band_start_nm = 1525.0;
  try {
    cfg.validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sensor.fiber[0].band_start_nm"), std::string::npos) << e.what();
  }
  cfg = SensorConfig{};
  cfg.cores = 2;
  EXPECT_THROW(cfg.validate(), std::invalid_argument);
  cfg = SensorConfig{};
  cfg.core_radius_m = -1.0;
  EXPECT_THROW(cfg.validate(), std::invalid_argument);
  EXPECT_NO_THROW(SensorConfig{}.validate());
}

}  // namespace
}  // namespace pbn
