// Tests of the series styles beyond a plain line, through a real OSMesa context: point markers
// (their shapes by their inked area), markers-only series in any order, vertical error bars,
// post-step lines, log10 axes (decades equally apart, their tick labels) and what validate()
// refuses on a log axis.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "pixels.hpp"
#include "render/figure.hpp"
#include "render/layout.hpp"
#include "render/render.hpp"

namespace tubeguard::render {
namespace {

using namespace testing;  // NOLINT: the pixel helpers

Renderer& R() { return SharedRenderer(); }

// Markers only, palette colour 0, no legend entry.
Series Points(std::vector<double> x, std::vector<double> y, Shape shape = Shape::circle,
              float size = 12.0f) {
  Series s;
  s.x = std::move(x);
  s.y = std::move(y);
  s.marker = shape;
  s.marker_size = size;
  s.line = false;
  return s;
}

// The centroid (pixel centres) of the pixels inked in kBlue within `r` pixels of (cx, cy).
std::pair<double, double> Centroid(const Image& img, double cx, double cy, int r) {
  double sx = 0, sy = 0, n = 0;
  for (int y = int(cy) - r; y <= int(cy) + r; ++y)
    for (int x = int(cx) - r; x <= int(cx) + r; ++x) {
      if (x < 0 || y < 0 || x >= img.width || y >= img.height) continue;
      const double c = Coverage(At(img, x, y), kBlue);
      sx += c * (x + 0.5), sy += c * (y + 0.5), n += c;
    }
  if (n == 0) return {std::nan(""), std::nan("")};
  return {sx / n, sy / n};
}

// Summed coverage of kBlue within `r` pixels of (cx, cy): a filled shape's area in pixels.
double InkedArea(const Image& img, double cx, double cy, int r) {
  double a = 0;
  for (int y = int(cy) - r; y <= int(cy) + r; ++y)
    for (int x = int(cx) - r; x <= int(cx) + r; ++x) a += Coverage(At(img, x, y), kBlue);
  return a;
}

// ---- markers ----------------------------------------------------------------------------------

// An open marker (a bound, not a measured point) is a ring: its centre is the plot's own
// colour, its edge the series'.
TEST(SeriesStyle, HollowMarkersAreRingsAroundThePlotColour) {
  Figure f = OnePanel();
  Series open = Points({5}, {0.5}, Shape::circle, 20.0f);
  open.hollow = true;
  f.panels[0].series.push_back(open);
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int px = int(fr.px(5)), py = int(fr.py(0.5));
  EXPECT_EQ(Count(img, px - 2, py - 2, px + 2, py + 2,
                  [](Rgb p) { return Inked(p, kBlue, kWhite, 0.05); }),
            0)
      << "expected the centre of an open marker unpainted";
  const double ring = InkedArea(img, px, py, 14);
  f.panels[0].series[0].hollow = false;
  const double disc = InkedArea(R().draw(f), px, py, 14);
  EXPECT_GT(ring, 0.4 * disc) << "expected the ring inked";
  EXPECT_LT(ring, 0.85 * disc) << "expected the ring to leave its middle out";
}

TEST(SeriesStyle, MarkersAreDrawnAtTheirPointsAndNothingBetween) {
  Figure f = OnePanel();
  f.panels[0].series.push_back(Points({2, 8, 5}, {0.3, 0.8, 0.5}));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{2, 0.3}, {8, 0.8}, {5, 0.5}}) {
    const double px = fr.px(x), py = fr.py(y);
    EXPECT_EQ(Count(img, int(px) - 2, int(py) - 2, int(px) + 2, int(py) + 2,
                    [](Rgb p) { return Inked(p, kBlue, kWhite, 0.95); }),
              25)
        << "expected a filled marker around (" << px << ", " << py << ") for the point (" << x
        << ", " << y << ")";
    const auto [mx, my] = Centroid(img, px, py, 12);
    EXPECT_NEAR(mx, px, 0.6) << "marker of (" << x << ", " << y << ") off in x";
    EXPECT_NEAR(my, py, 0.6) << "marker of (" << x << ", " << y << ") off in y";
  }
  // No line joins them: halfway between the points there is no series colour.
  for (const auto& [x, y] : std::vector<std::pair<double, double>>{{3.5, 0.4}, {6.5, 0.65}})
    EXPECT_EQ(Count(img, int(fr.px(x)) - 4, int(fr.py(y)) - 4, int(fr.px(x)) + 4, int(fr.py(y)) + 4,
                    [](Rgb p) { return Inked(p, kBlue, kWhite, 0.2); }),
              0)
        << "expected no line between markers at (" << x << ", " << y << ")";
}

TEST(SeriesStyle, ShapesCoverTheirAreas) {
  // 20 px across: a square covers 400 px, a circle pi/4 of that, a diamond half, the
  // equilateral triangle as tall as the square sqrt(3)/3 of it.
  const std::vector<std::pair<Shape, double>> shapes = {{Shape::square, 400.0},
                                                        {Shape::circle, 314.16},
                                                        {Shape::diamond, 200.0},
                                                        {Shape::triangle, 230.9}};
  for (const auto& [shape, area] : shapes) {
    Figure f = OnePanel();
    f.panels[0].series.push_back(Points({5}, {0.5}, shape, 20.0f));
    const Frame fr = FrameOf(f);
    ASSERT_TRUE(fr.found()) << fr;
    const Image img = R().draw(f);
    const double got = InkedArea(img, fr.px(5), fr.py(0.5), 16);
    EXPECT_NEAR(got, area, area * 0.04) << "shape " << int(shape);
    const auto [mx, my] = Centroid(img, fr.px(5), fr.py(0.5), 16);
    EXPECT_NEAR(mx, fr.px(5), 0.5) << "shape " << int(shape);
    EXPECT_NEAR(my, fr.py(0.5), 0.5) << "shape " << int(shape);
  }
}

TEST(SeriesStyle, MarkersScaleWithTheFigure) {
  Figure f = OnePanel(800, 600);
  f.scale = 2.0;
  f.panels[0].series.push_back(Points({5}, {0.5}, Shape::square, 10.0f));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  EXPECT_NEAR(InkedArea(R().draw(f), fr.px(5), fr.py(0.5), 16), 400.0, 16.0)
      << "expected 10 points at scale 2 to be 20 px across";
}

TEST(SeriesStyle, MarkersOnlySeriesMayBeUnorderedAndSetTheExtent) {
  // No xlim: the extent is the series' x from 1 to 9 whatever their order, so x 5 is central.
  Figure f = OnePanel();
  f.xlim.reset();
  f.panels[0].series.push_back(Points({5, 9, 1}, {0.5, 0.5, 0.5}, Shape::circle, 10.0f));
  const Image img = R().draw(f);
  Figure blank = Blank(f);
  blank.xlim = {1.0, 9.0};
  const Image frame_img = R().draw(blank);
  const Frame fr = FindFrame(frame_img, frame_img.width / 2, frame_img.height / 2);
  ASSERT_TRUE(fr.found()) << fr;
  const double centre = (fr.left + fr.right + 1) / 2.0;
  const auto [mx, my] = Centroid(img, centre, fr.top + fr.height() / 2, 10);
  EXPECT_NEAR(mx, centre, 0.6) << "expected the point x 5 at the centre of x 1..9; " << fr;
}

TEST(SeriesStyle, LegendOfAMarkersOnlySeriesShowsTheMarker) {
  Figure f = OnePanel();
  Series s = Points({5}, {0.1}, Shape::square, 10.0f);
  s.label = "detected";
  f.panels[0].series.push_back(s);
  const Frame fr = FrameOf(f);
  const Image img = R().draw(f);
  // The legend sits in a top corner, away from the point at the bottom: a 10 px square of the
  // series colour, and no 26 px line sample.
  int best_row = -1, best = 0;
  for (int y = fr.top + 1; y < int(fr.py(0.5)); ++y) {
    const int n =
        Count(img, fr.left + 1, y, fr.right - 1, y, [](Rgb p) { return Inked(p, kBlue); });
    if (n > best) best = n, best_row = y;
  }
  EXPECT_GE(best, 9) << "expected the marker in the legend";
  EXPECT_LE(best, 11) << "expected no line sample beside the marker, row " << best_row;
}

// ---- error bars -------------------------------------------------------------------------------

TEST(SeriesStyle, ErrorBarSpansLoToHi) {
  Figure f = OnePanel();
  Series s = Points({5}, {0.5}, Shape::none);
  s.width = 3.0f;
  s.y_lo = {0.2};
  s.y_hi = {0.8};
  f.panels[0].series.push_back(s);
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int column = int(fr.px(5));
  int first = -1, last = -1;
  for (int y = fr.top + 1; y < fr.bottom; ++y)
    if (Inked(At(img, column, y), kBlue)) {
      if (first < 0) first = y;
      last = y;
    }
  ASSERT_GE(first, 0) << "expected an error bar in column " << column;
  EXPECT_NEAR(first + 0.5, fr.py(0.8), 1.5) << "expected the bar to start at y_hi 0.8";
  EXPECT_NEAR(last + 0.5, fr.py(0.2), 1.5) << "expected the bar to end at y_lo 0.2";
  EXPECT_EQ(Count(img, column, first, column, last, [](Rgb p) { return Inked(p, kBlue); }),
            last - first + 1)
      << "expected the bar unbroken";
  // Caps: short horizontal strokes at both ends, wider than the bar.
  for (double y : {0.2, 0.8})
    EXPECT_GE(Count(img, column - 6, int(fr.py(y)), column + 6, int(fr.py(y)),
                    [](Rgb p) { return Inked(p, kBlue); }),
              6)
        << "expected a cap at " << y;
}

TEST(SeriesStyle, ErrorBarsWidenTheAutomaticRange) {
  Figure f = OnePanel();
  f.panels[0].ylim.reset();
  Series s = Points({5}, {0.5}, Shape::circle, 8.0f);
  s.y_lo = {0.0};
  s.y_hi = {1.0};
  f.panels[0].series.push_back(s);
  Figure withFrame = Blank(f);
  withFrame.panels[0].ylim = {-0.05, 1.05};  // the automatic range pads 5 % each side
  const Image ref = R().draw(withFrame);
  const Frame fr = FindFrame(ref, ref.width / 2, ref.height / 2);
  const Image img = R().draw(f);
  EXPECT_EQ(img.rgb.size(), ref.rgb.size());
  // The bar's top cap lies inside the frame, 5 % of its height below the top.
  const int column = fr.left + int(fr.width() / 2);
  int first = -1;
  for (int y = fr.top + 1; y < fr.bottom && first < 0; ++y)
    if (Inked(At(img, column, y), kBlue)) first = y;
  EXPECT_NEAR(first, fr.top + 0.05 / 1.1 * fr.height(), 2.0) << fr;
}

// ---- steps ------------------------------------------------------------------------------------

TEST(SeriesStyle, StepLineHoldsEachValueUntilTheNextPoint) {
  Figure f = OnePanel();
  Series s;
  s.x = {2, 6, 8};
  s.y = {0.2, 0.8, 0.8};
  s.width = 3.0f;
  s.step = true;
  f.panels[0].series.push_back(s);
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  auto ink = [&](double x, double y) {
    return Count(img, int(fr.px(x)) - 1, int(fr.py(y)) - 1, int(fr.px(x)) + 1, int(fr.py(y)) + 1,
                 [](Rgb p) { return Inked(p, kBlue); });
  };
  EXPECT_GT(ink(4, 0.2), 0) << "expected y 0.2 held from x 2 to 6";
  EXPECT_GT(ink(6, 0.5), 0) << "expected the riser at x 6";
  EXPECT_GT(ink(7, 0.8), 0) << "expected y 0.8 from x 6 on";
  EXPECT_EQ(ink(4, 0.5), 0) << "expected no straight line from (2, 0.2) to (6, 0.8)";
}

// ---- log axes ---------------------------------------------------------------------------------

TEST(SeriesStyle, LogXAxisPutsDecadesEquallyApart) {
  Figure f = OnePanel();
  f.xlog = true;
  f.xlim = {0.1, 1000.0};
  f.xlabel = "false alarms per hour";
  f.panels[0].series.push_back(Points({1, 10, 100}, {0.5, 0.5, 0.5}, Shape::circle, 8.0f));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  std::vector<double> xs;
  for (int k = 0; k < 3; ++k) {
    // 4 decades across: 10^k sits at (k + 1) / 4 of the width.
    const double want = fr.left + (k + 1) / 4.0 * fr.width();
    xs.push_back(Centroid(img, want, fr.py(0.5), 8).first);
    EXPECT_NEAR(xs.back(), want, 1.0) << "10^" << k << "; " << fr;
  }
  EXPECT_NEAR(xs[1] - xs[0], xs[2] - xs[1], 0.5) << "expected 1, 10 and 100 equally apart";
}

TEST(SeriesStyle, LogYAxisPutsDecadesEquallyApart) {
  Figure f = OnePanel();
  f.panels[0].ylog = true;
  f.panels[0].ylim = {1.0, 1000.0};
  Series s;
  s.x = {0, 10};
  s.y = {10, 10};
  s.width = 3.0f;
  f.panels[0].series.push_back(s);
  s.y = {100, 100};
  s.color = 1;
  f.panels[0].series.push_back(s);
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  auto row_of = [&](Rgb ink) {
    double sum = 0, n = 0;
    const int x = fr.left + int(fr.width() / 3);
    for (int y = fr.top + 1; y < fr.bottom; ++y) {
      const double c = Coverage(At(img, x, y), ink);
      sum += c * (y + 0.5), n += c;
    }
    return sum / n;
  };
  EXPECT_NEAR(row_of(kBlue), fr.bottom + 1 - fr.height() / 3, 1.0) << "y 10: a third up; " << fr;
  EXPECT_NEAR(row_of(kOrange), fr.bottom + 1 - 2 * fr.height() / 3, 1.0)
      << "y 100: two thirds up; " << fr;
}

TEST(SeriesStyle, LogAutomaticRangeCoversThePositiveData) {
  Figure f = OnePanel();
  f.panels[0].ylog = true;
  f.panels[0].ylim.reset();
  f.panels[0].series.push_back(Points({2, 8}, {0.01, 100}, Shape::square, 6.0f));
  EXPECT_NO_THROW(R().draw(f));
  const Image img = R().draw(f);
  EXPECT_GT(Count(img, 0, 0, img.width - 1, img.height - 1, [](Rgb p) { return Inked(p, kBlue); }),
            40)
      << "expected both markers within the automatic log range";
}

TEST(LogTicks, DecadesAndTheirLabels) {
  const Ticks t = log_ticks(0.01, 1000, 8);
  ASSERT_EQ(t.values.size(), 6u);
  EXPECT_TRUE(t.log);
  const std::vector<std::string> want = {"0.01", "0.1", "1", "10", "100", "1e3"};
  for (std::size_t i = 0; i < want.size(); ++i) {
    EXPECT_NEAR(std::log10(t.values[i]), double(i) - 2, 1e-12);
    EXPECT_EQ(axis_label(t.values[i], t), want[i]);
  }
  EXPECT_EQ(log_tick_label(0.001), "1e\u22123");
  EXPECT_EQ(log_tick_label(2e4), "2e4");
  EXPECT_EQ(log_tick_label(0.05), "0.05");
}

TEST(LogTicks, ManyDecadesAreThinnedToMultiplesOfTheStep) {
  const Ticks t = log_ticks(1e-6, 1e6, 4);
  ASSERT_FALSE(t.values.empty());
  EXPECT_LE(t.values.size(), 5u);
  bool has_one = false;
  for (double v : t.values) has_one = has_one || std::fabs(v - 1.0) < 1e-12;
  EXPECT_TRUE(has_one) << "expected 1 among the thinned decades";
}

TEST(LogTicks, LessThanTwoDecadesUseOneTwoFive) {
  const Ticks t = log_ticks(0.3, 4, 6);
  const std::vector<double> want = {0.5, 1, 2};
  ASSERT_EQ(t.values.size(), want.size());
  for (std::size_t i = 0; i < want.size(); ++i) EXPECT_NEAR(t.values[i], want[i], 1e-12);
  // Less than a factor 2.5: linear ticks, still inside the range.
  const Ticks narrow = log_ticks(3, 4, 6);
  ASSERT_GE(narrow.values.size(), 2u);
  for (double v : narrow.values) {
    EXPECT_GE(v, 3);
    EXPECT_LE(v, 4);
  }
}

// ---- caption and panel titles -----------------------------------------------------------------

TEST(SeriesStyle, CaptionTakesARowUnderTheTitle) {
  Figure f = OnePanel();
  f.title = "Campaign";
  const Frame without = FrameOf(f);
  f.caption = "no false alarm: drawn at 0.5 / hours observed";
  const Frame with = FrameOf(f);
  ASSERT_TRUE(with.found()) << with;
  EXPECT_GT(with.top, without.top + 10) << "expected the plots to start lower";
  const Image img = R().draw(f);
  EXPECT_GT(Count(img, 0, without.top - 4, img.width - 1, with.top - 2,
                  [](Rgb p) { return Inked(p, kMuted); }),
            20)
      << "expected the caption's text between the title and the plot";
}

TEST(SeriesStyle, PanelTitleIsBoxedTopLeftAndTheLegendKeepsClear) {
  Figure f = OnePanel();
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  auto dark_top_left = [&](const Image& img) {
    return Count(img, fr.left + 10, fr.top + 10, fr.left + 100, fr.top + 26,
                 [](Rgb p) { return DarkNeutral(p, 120); });
  };
  EXPECT_EQ(dark_top_left(R().draw(f)), 0);
  f.panels[0].title = "radius=0.01";
  EXPECT_GT(dark_top_left(R().draw(f)), 20) << "expected the title's text in the top-left corner";
  // The data low in the panel would put the legend top right; a title wide enough that the two
  // would overlap sends it to the bottom (which it then shares with the data) instead.
  Figure g = f;
  g.panels[0].title.clear();
  Series s;
  s.label = "a long enough legend entry";
  s.x = {0, 10};
  s.y = {0.1, 0.1};
  g.panels[0].series.push_back(s);
  auto legend_bottom = [&](const Image& img) {
    return Count(img, fr.left + 5, int(fr.py(0.3)), fr.right - 5, fr.bottom - 5,
                 [](Rgb p) { return DarkNeutral(p, 120); });
  };
  EXPECT_EQ(legend_bottom(R().draw(g)), 0) << "expected the legend top right without a title";
  g.panels[0].title = std::string(18, 'W');
  const Image img = R().draw(g);
  EXPECT_GT(dark_top_left(img), 20) << "expected the wide title drawn";
  EXPECT_GT(legend_bottom(img), 20) << "expected the legend moved to a bottom corner";
}

// ---- validate ---------------------------------------------------------------------------------

std::string Refused(const std::function<void(Figure&)>& change) {
  Figure f = OnePanel();
  change(f);
  try {
    validate(f);
  } catch (const RenderError& e) {
    return e.field();
  }
  return "";
}

TEST(SeriesStyle, ValidateRefusesNonPositiveValuesOnLogAxes) {
  auto series = [](std::vector<double> x, std::vector<double> y) {
    return [x, y](Figure& f) { f.panels[0].series.push_back(Points(x, y)); };
  };
  auto both = [](const std::function<void(Figure&)>& a, const std::function<void(Figure&)>& b) {
    return [a, b](Figure& f) { a(f), b(f); };
  };
  auto xlog = [](Figure& f) { f.xlog = true, f.xlim = {0.1, 10.0}; };
  auto ylog = [](Figure& f) { f.panels[0].ylog = true, f.panels[0].ylim = {0.1, 10.0}; };
  EXPECT_EQ(Refused(both(xlog, series({1, 0}, {1, 1}))), "panels[0].series[0].x");
  EXPECT_EQ(Refused(both(xlog, series({1, -2}, {1, 1}))), "panels[0].series[0].x");
  EXPECT_EQ(Refused(both(ylog, series({1, 2}, {1, -1}))), "panels[0].series[0].y");
  EXPECT_EQ(Refused(both(ylog, series({1, 2}, {1, 0}))), "panels[0].series[0].y");
  EXPECT_EQ(Refused([](Figure& f) { f.xlog = true, f.xlim = {0.0, 10.0}; }), "from");
  EXPECT_EQ(Refused([](Figure& f) {
              f.panels[0].ylog = true, f.panels[0].ylim = {-1.0, 1.0};
            }),
            "panels[0].ylim");
  EXPECT_EQ(Refused(both(ylog,
                         [](Figure& f) {
                           Series s = Points({1}, {1});
                           s.y_lo = {0.0}, s.y_hi = {2.0};
                           f.panels[0].series.push_back(s);
                         })),
            "panels[0].series[0].y_lo");
  EXPECT_EQ(Refused(both(ylog,
                         [](Figure& f) {
                           f.panels[0].hlines.push_back({0.0, "", 7});
                         })),
            "panels[0].hlines[0]");
  EXPECT_EQ(Refused(both(xlog, [](Figure& f) { f.inset = Inset{1, 2, 0, {}}; })), "inset");
  // The same data on linear axes are fine, and NaN still only breaks a line on a log axis.
  EXPECT_EQ(Refused(series({1, 0}, {1, -1})), "");
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(Refused(both(both(xlog, ylog), series({1, 2}, {nan, 1}))), "");
}

TEST(SeriesStyle, ValidateRefusesBadErrorBarsAndMarkerSizes) {
  EXPECT_EQ(Refused([](Figure& f) {
              Series s = Points({1, 2}, {1, 1});
              s.y_lo = {0.5};
              s.y_hi = {1.5, 1.5};
              f.panels[0].series.push_back(s);
            }),
            "panels[0].series[0].y_lo");
  EXPECT_EQ(Refused([](Figure& f) {
              f.panels[0].series.push_back(Points({1}, {1}));
              f.panels[0].series.push_back(Points({1}, {1}, Shape::diamond, 0.0f));
            }),
            "panels[0].series[1].marker_size");
  EXPECT_EQ(
      Refused([](Figure& f) { f.panels[0].series.push_back(Points({1}, {1}, Shape::none, 0.0f)); }),
      "")
      << "expected the size of no marker not to matter";
}

TEST(SeriesStyle, SameStyledFigureGivesSameBytes) {
  Figure f = OnePanel(320, 240);
  f.xlog = true;
  f.xlim = {0.05, 200.0};
  f.panels[0].ylim = {0.0, 1.0};
  Series s = Points({0.1, 1, 10, 100}, {0.2, 0.5, 0.7, 0.9}, Shape::triangle, 9.0f);
  s.line = true;
  s.label = "CUSUM";
  s.y_lo = {0.1, 0.4, 0.6, 0.85};
  s.y_hi = {0.3, 0.6, 0.8, 0.95};
  f.panels[0].series.push_back(s);
  Series c;
  c.x = {0.1, 3, 30};
  c.y = {0.1, 0.4, 0.6};
  c.step = true;
  c.color = 2;
  c.label = "CDF";
  f.panels[0].series.push_back(c);
  EXPECT_EQ(R().png(f), R().png(f));
}

}  // namespace
}  // namespace tubeguard::render
