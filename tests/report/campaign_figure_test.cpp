// Tests of the campaign figures (report/campaign_figure.hpp) from summaries built by hand: which
// panels, curves, labels and axes they hold, where a setting without false alarms goes on the
// log axis, the caps, the errors, and identical PNG bytes from identical summaries (rendered for
// real through OSMesa).
#include "report/campaign_figure.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "render/render.hpp"

namespace tubeguard::report {
namespace {

using campaign::CampaignSummary;
using campaign::PointSummary;
using campaign::SettingSummary;
using render::RenderError;

// A setting of `detector` (k = 0: as configured, else the k-th swept one) whose numbers follow
// from (point, k), so that every value in a figure can be traced back.
SettingSummary Setting(const std::string& detector, int k, long point) {
  SettingSummary s;
  s.detector = detector;
  s.label = k == 0 ? detector : detector + "#" + std::to_string(k);
  if (k > 0) s.params = {{"threshold", 0.1 * k}};
  s.runs = 10;
  s.attacked = 8;
  s.detected = 8 - k;
  s.detection_probability = s.detected / 8.0;
  for (long i = 0; i < s.detected; ++i) s.delays.push_back(1.0 + point + 0.5 * i + k);
  s.delay_mean = 2.0 + point + k;
  s.delay_median = 1.5 + point + k;
  s.delay_p90 = 4.0 + point + k;
  s.attack_free_hours = 2.0;
  s.false_alarms = k == 0 ? 0 : 3 * k;  // as configured: none
  s.false_alarms_per_hour = s.false_alarms / s.attack_free_hours;
  return s;
}

// A grid of the tube radius (given out of order) by the attack's slope, the last axis
// fastest; detectors "primary" and "chi2", each as configured and swept twice.
CampaignSummary Summary(std::vector<double> radii = {0.02, 0.005, 0.01},
                        std::vector<double> slopes = {0.001, 0.002}) {
  CampaignSummary s;
  s.name = "tube sweep";
  s.axes = {"controller.tube.radius", "attacks[0].profile.slope"};
  for (double r : radii)
    for (double sl : slopes) {
      PointSummary p;
      p.point = static_cast<long>(s.points.size());
      p.values = {r, sl};
      p.runs = 10;
      p.iae_mean = 100 * r + 1000 * sl;
      for (const char* d : {"primary", "chi2"})
        for (int k = 0; k < 3; ++k) p.settings.push_back(Setting(d, k, p.point));
      s.points.push_back(std::move(p));
    }
  s.runs = 10 * static_cast<long>(s.points.size());
  return s;
}

std::string Refused(const std::function<render::Figure(const CampaignSummary&)>& figure,
                    const CampaignSummary& s) {
  try {
    figure(s);
  } catch (const RenderError& e) {
    return e.field();
  }
  return "";
}

bool Contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

render::Renderer& R() {
  static render::Renderer renderer;
  return renderer;
}

// ---- trade-off --------------------------------------------------------------------------------

TEST(TradeoffFigure, OneCurvePerCombinationOfTheOtherAxes) {
  const CampaignSummary s = Summary();
  const render::Figure f = tradeoff_figure(s);
  EXPECT_EQ(f.width, 1600);
  EXPECT_EQ(f.height, 1200);
  EXPECT_EQ(f.theme, render::Theme::light);
  EXPECT_EQ(f.xlabel, "controller.tube.radius");
  EXPECT_FALSE(f.xlog);
  ASSERT_EQ(f.panels.size(), 2u);
  const auto& delay = f.panels[0].series;
  ASSERT_EQ(delay.size(), 2u);
  EXPECT_EQ(delay[0].label, "attacks[0].profile.slope=0.001");
  EXPECT_EQ(delay[1].label, "attacks[0].profile.slope=0.002");
  EXPECT_EQ(f.panels[1].series.size(), 2u);
  for (const auto& se : delay) {
    EXPECT_NE(se.marker, render::Shape::none) << se.label;
    EXPECT_TRUE(se.line) << se.label;
    EXPECT_EQ(se.x, (std::vector<double>{0.005, 0.01, 0.02})) << "expected x sorted";
  }
  EXPECT_NE(delay[0].marker, delay[1].marker) << "expected curves told apart by shape too";
  EXPECT_NE(delay[0].color, delay[1].color);
}

TEST(TradeoffFigure, DelayOfThePrimarySettingWithBarsFromMedianToP90) {
  const CampaignSummary s = Summary();
  const render::Figure f = tradeoff_figure(s);
  // Curve 1 (slope 0.002), x 0.005: the grid point radius 0.005, slope 0.002, index 3.
  const render::Series& se = f.panels[0].series[1];
  const SettingSummary& primary = s.points[3].settings[0];
  ASSERT_EQ(primary.label, "primary");
  EXPECT_EQ(se.y[0], *primary.delay_mean);
  EXPECT_EQ(se.y_lo[0], *primary.delay_median);
  EXPECT_EQ(se.y_hi[0], *primary.delay_p90);
  EXPECT_EQ(f.panels[1].series[1].y[0], s.points[3].iae_mean);
  EXPECT_TRUE(Contains(f.caption,
                       "mean delay of the detected runs of the primary setting with "
                       "the shortest one at most 1 false alarm an hour"))
      << f.caption;
  EXPECT_TRUE(Contains(f.caption, "median to 90th percentile")) << f.caption;
  EXPECT_FALSE(f.panels[1].legend) << "expected one legend, on the top panel";
}

// The trade-off compares delays at a matched false-alarm rate: of the primary detector's
// settings, the fastest within 1 false alarm an hour, so a setting that is fast because it
// alarms all the time is not the one shown; axes start at 0.
TEST(TradeoffFigure, ShowsTheFastestSettingWithinTheFalseAlarmRateOnAxesFromZero) {
  CampaignSummary s = Summary();
  SettingSummary& swept = s.points[3].settings[1];  // primary#1: 3 alarms in 2 h
  swept.delay_mean = 0.5;
  const render::Figure f = tradeoff_figure(s);
  EXPECT_EQ(f.panels[0].series[1].y[0], *s.points[3].settings[0].delay_mean)
      << "expected the configured setting: the faster one has 1.5 false alarms an hour";
  swept.false_alarms = 2, swept.false_alarms_per_hour = 1.0;
  EXPECT_EQ(tradeoff_figure(s).panels[0].series[1].y[0], 0.5);
  for (const render::Panel& p : f.panels) {
    ASSERT_TRUE(p.ylim);
    EXPECT_EQ(p.ylim->first, 0.0);
  }
  for (SettingSummary& set : s.points[3].settings) set.false_alarms_per_hour = 5.0;
  EXPECT_TRUE(std::isnan(tradeoff_figure(s).panels[0].series[1].y[0]))
      << "expected a gap where no setting is within the rate";
}

TEST(TradeoffFigure, APointWithoutDetectionsIsAGap) {
  CampaignSummary s = Summary();
  SettingSummary& p = s.points[0].settings[0];
  p.detected = 0, p.delays.clear();
  p.delay_mean.reset(), p.delay_median.reset(), p.delay_p90.reset(), p.delay_max.reset();
  const render::Figure f = tradeoff_figure(s);
  // Point 0 is radius 0.02 (x index 2 of curve 0).
  EXPECT_TRUE(std::isnan(f.panels[0].series[0].y[2]));
  EXPECT_TRUE(std::isnan(f.panels[0].series[0].y_hi[2]));
  EXPECT_NO_THROW(render::validate(f));
}

TEST(TradeoffFigure, ASingleAxisGivesOneUnlabelledCurve) {
  CampaignSummary s = Summary({0.01, 0.03}, {0.001});
  s.axes.pop_back();
  for (PointSummary& p : s.points) p.values.pop_back();
  const render::Figure f = tradeoff_figure(s);
  ASSERT_EQ(f.panels[0].series.size(), 1u);
  EXPECT_EQ(f.panels[0].series[0].label, "");
  ASSERT_TRUE(f.xlim);
  EXPECT_LT(f.xlim->first, 0.01);
  EXPECT_GT(f.xlim->second, 0.03);
}

TEST(TradeoffFigure, AtMostEightCurves) {
  std::vector<double> slopes;
  for (int i = 1; i <= 10; ++i) slopes.push_back(0.001 * i);
  const render::Figure f = tradeoff_figure(Summary({0.01, 0.02}, slopes));
  EXPECT_EQ(f.panels[0].series.size(), std::size_t(kMaxCampaignCurves));
  EXPECT_EQ(f.panels[1].series.size(), std::size_t(kMaxCampaignCurves));
  EXPECT_TRUE(Contains(f.caption, "first 8 of 10 combinations shown")) << f.caption;
}

TEST(TradeoffFigure, NeedsANumericFirstAxis) {
  CampaignSummary none = Summary({0.01}, {0.001});
  none.axes.clear();
  none.points[0].values.clear();
  EXPECT_EQ(Refused(tradeoff_figure, none), "grid");
  CampaignSummary text = Summary();
  for (PointSummary& p : text.points) p.values[0] = "ramp";
  EXPECT_EQ(Refused(tradeoff_figure, text), "grid");
  CampaignSummary empty = Summary();
  empty.points.clear();
  EXPECT_EQ(Refused(tradeoff_figure, empty), "grid");
  try {
    tradeoff_figure(text);
  } catch (const RenderError& e) {
    EXPECT_TRUE(Contains(e.what(), "controller.tube.radius")) << e.what();
  }
}

// ---- detection against false alarms -----------------------------------------------------------

TEST(RocFigure, OnePanelPerPointOneCurvePerDetector) {
  const CampaignSummary s = Summary();
  const render::Figure f = roc_figure(s);
  EXPECT_TRUE(f.xlog);
  ASSERT_EQ(f.panels.size(), 6u);
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    const render::Panel& p = f.panels[i];
    EXPECT_FALSE(p.ylog);
    ASSERT_TRUE(p.ylim);
    EXPECT_LE(p.ylim->first, 0.0);
    EXPECT_GE(p.ylim->second, 1.0);
    // A curve per detector, then the open markers of each one's settings without false alarms.
    ASSERT_EQ(p.series.size(), 4u);
    EXPECT_EQ(p.series[0].label, "primary");
    EXPECT_EQ(p.series[1].label, "chi2");
    EXPECT_TRUE(p.series[2].hollow && p.series[3].hollow);
    for (std::size_t k = 0; k < 2; ++k) {
      const render::Series& se = p.series[k];
      EXPECT_FALSE(se.hollow);
      EXPECT_EQ(se.x.size(), 3u) << "expected the configured and both swept settings";
      EXPECT_TRUE(std::is_sorted(se.x.begin(), se.x.end())) << "expected points by x";
      EXPECT_NE(se.marker, render::Shape::none);
    }
    EXPECT_EQ(p.legend, i == 0);
  }
  EXPECT_EQ(f.panels[0].title, "controller.tube.radius=0.02, attacks[0].profile.slope=0.001");
  EXPECT_EQ(f.panels[3].title, "controller.tube.radius=0.005, attacks[0].profile.slope=0.002");
  EXPECT_NO_THROW(render::validate(f));
}

TEST(RocFigure, ZeroFalseAlarmsAreDrawnAtHalfAnAlarmOverTheHoursObserved) {
  CampaignSummary s = Summary();
  s.points[0].settings[0].attack_free_hours = 4.0;  // primary as configured: no false alarm
  const render::Figure f = roc_figure(s);
  const render::Series& primary = f.panels[0].series[0];
  // By x: 0.5 / 4 h = 0.125, then the swept ones at 3 / 2 h and 6 / 2 h.
  ASSERT_EQ(primary.x.size(), 3u);
  EXPECT_DOUBLE_EQ(primary.x[0], 0.125);
  EXPECT_DOUBLE_EQ(primary.x[1], 1.5);
  EXPECT_DOUBLE_EQ(primary.x[2], 3.0);
  EXPECT_DOUBLE_EQ(primary.y[0], 1.0);
  EXPECT_DOUBLE_EQ(primary.y[2], 6.0 / 8.0);
  EXPECT_TRUE(
      Contains(f.caption, "no false alarm (12 settings): drawn open at 0.5 / attack-free hours"))
      << f.caption;
  // Over the configured setting's point, an open marker: its x is a bound.
  const render::Series& bound = f.panels[0].series[2];
  EXPECT_TRUE(bound.hollow);
  EXPECT_FALSE(bound.line);
  EXPECT_EQ(bound.label, "");
  EXPECT_EQ(bound.x, (std::vector<double>{0.125}));
  EXPECT_EQ(bound.y, (std::vector<double>{1.0}));
  ASSERT_TRUE(f.xlim);
  EXPECT_GT(f.xlim->first, 0.0);
  EXPECT_LT(f.xlim->first, 0.125);
  EXPECT_GT(f.xlim->second, 3.0);
}

TEST(RocFigure, SettingsNeverObservedAttackFreeAreLeftOut) {
  CampaignSummary s = Summary();
  s.points[1].settings[1].attack_free_hours = 0.0;
  s.points[1].settings[1].false_alarms_per_hour = 0.0;
  const render::Figure f = roc_figure(s);
  EXPECT_EQ(f.panels[1].series[0].x.size(), 2u);
  EXPECT_EQ(f.panels[0].series[0].x.size(), 3u);
  EXPECT_TRUE(Contains(f.caption, "1 without attack-free time or attacked runs left out"))
      << f.caption;
  for (auto& p : s.points)
    for (auto& set : p.settings) set.attack_free_hours = 0.0;
  EXPECT_EQ(Refused(roc_figure, s), "attack_free_hours");
}

TEST(RocFigure, AtMostSixPanels) {
  const render::Figure f = roc_figure(Summary({0.005, 0.01, 0.02, 0.04}, {0.001, 0.002}));
  EXPECT_EQ(f.panels.size(), std::size_t(kMaxCampaignPanels));
  EXPECT_TRUE(Contains(f.caption, "first 6 of 8 grid points shown")) << f.caption;
  CampaignSummary empty = Summary();
  empty.points.clear();
  EXPECT_EQ(Refused(roc_figure, empty), "points");
}

TEST(RocFigure, WithoutAGridOnePanelWithoutATitle) {
  CampaignSummary s = Summary({0.01}, {0.001});
  s.axes.clear();
  s.points[0].values.clear();
  const render::Figure f = roc_figure(s);
  ASSERT_EQ(f.panels.size(), 1u);
  EXPECT_EQ(f.panels[0].title, "");
}

// ---- detection delays -------------------------------------------------------------------------

TEST(DelayFigure, StepCdfPerConfiguredSettingToppingOutAtTheDetectionProbability) {
  CampaignSummary s = Summary();
  s.points[2].settings[3].detected = 5;  // chi2 as configured at point 2: 5 of 8
  s.points[2].settings[3].delays.resize(5);
  const render::Figure f = delay_figure(s);
  EXPECT_EQ(f.xlabel, "detection delay [s]");
  EXPECT_FALSE(f.xlog);
  ASSERT_EQ(f.panels.size(), 6u);
  for (std::size_t i = 0; i < f.panels.size(); ++i) {
    const render::Panel& p = f.panels[i];
    ASSERT_EQ(p.series.size(), 2u) << "expected primary and chi2 as configured, no swept ones";
    EXPECT_EQ(p.series[0].label, "primary: 8 of 8 detected");
    for (const render::Series& se : p.series) {
      EXPECT_TRUE(se.step);
      EXPECT_EQ(se.x.front(), 0.0);
      EXPECT_EQ(se.y.front(), 0.0);
      EXPECT_TRUE(std::is_sorted(se.x.begin(), se.x.end()));
      EXPECT_EQ(se.x.back(), f.xlim->second) << "expected the plateau to reach the right edge";
    }
  }
  const render::Series& chi2 = f.panels[2].series[1];
  EXPECT_EQ(chi2.label, "chi2: 5 of 8 detected");
  EXPECT_DOUBLE_EQ(chi2.y.back(), 5.0 / 8.0);
  ASSERT_EQ(chi2.x.size(), 7u);  // (0, 0), five delays, the plateau
  EXPECT_DOUBLE_EQ(chi2.x[1], s.points[2].settings[3].delays[0]);
  EXPECT_DOUBLE_EQ(chi2.y[1], 1.0 / 8.0);
  ASSERT_TRUE(f.xlim);
  EXPECT_EQ(f.xlim->first, 0.0);
  EXPECT_NO_THROW(render::validate(f));
}

TEST(DelayFigure, SettingsWithoutAttackedRunsAreLeftOut) {
  CampaignSummary s = Summary();
  s.points[0].settings[0].attacked = 0;
  const render::Figure f = delay_figure(s);
  EXPECT_EQ(f.panels[0].series.size(), 1u);
  EXPECT_TRUE(Contains(f.caption, "1 settings without attacked runs left out")) << f.caption;
  CampaignSummary empty = Summary();
  empty.points.clear();
  EXPECT_EQ(Refused(delay_figure, empty), "points");
}

// ---- rendered ---------------------------------------------------------------------------------

TEST(CampaignFigures, RenderToTheSameBytesTwice) {
  const CampaignSummary s = Summary();
  for (const auto& figure : {tradeoff_figure, roc_figure, delay_figure}) {
    const render::Figure f = figure(s);
    std::string a, b;
    ASSERT_NO_THROW(a = R().png(f)) << f.title;
    ASSERT_NO_THROW(b = R().png(figure(Summary())));
    EXPECT_TRUE(a == b) << "expected identical PNG bytes for " << f.title;
    const render::DecodedPng d = render::decode_png(a);
    EXPECT_EQ(d.image.width, 1600);
    EXPECT_EQ(d.image.height, 1200);
    ASSERT_FALSE(d.text.empty());
    EXPECT_EQ(d.text[0].key, "Title");
    EXPECT_EQ(d.text[0].value, f.title);
  }
}

}  // namespace
}  // namespace tubeguard::report
