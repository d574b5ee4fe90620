// Tests of render::Renderer through a real OSMesa context: known figures drawn and their pixels
// checked (background, reference lines, series, spans, markers, text), edge cases of the data
// (empty, NaN, a single sample), and identical bytes for identical figures, on any thread.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "pixels.hpp"
#include "render/figure.hpp"
#include "render/render.hpp"

namespace tubeguard::render {
namespace {

using namespace testing;  // NOLINT: the pixel helpers

Renderer& R() { return SharedRenderer(); }

std::vector<double> Linspace(double lo, double hi, int n) {
  std::vector<double> v(n);
  for (int i = 0; i < n; ++i) v[i] = lo + (hi - lo) * i / (n - 1);
  return v;
}

// A solid, 3 px wide series in palette colour 0 without a legend entry.
Series Line(std::vector<double> x, std::vector<double> y) {
  return Series{"", std::move(x), std::move(y), 0, 3.0f, Dash::solid};
}

// Something of everything, for the byte-identity tests.
Figure Rich(int width = 320, int height = 240) {
  Figure f;
  f.title = "Tank levels \u2212 run 7";
  f.width = width;
  f.height = height;
  Panel a, b;
  a.ylabel = "level [m]";
  b.ylabel = "residual";
  const std::vector<double> x = Linspace(0, 60, 2000);
  std::vector<double> y1, y2, r;
  for (double t : x) {
    y1.push_back(0.8 * (1 - std::exp(-t / 8)));
    y2.push_back(0.7 * (1 - std::exp(-t / 12)) + 0.01 * std::sin(3 * t));
    r.push_back(t > 30 && t < 32 ? std::numeric_limits<double>::quiet_NaN()
                                 : 0.02 + 0.01 * std::sin(t));
  }
  a.series.push_back({"h1 true", x, y1, 0, 2.0f, Dash::solid});
  a.series.push_back({"h2 measured", x, y2, 1, 1.5f, Dash::dashed});
  a.hlines.push_back({0.8, "setpoint", 7, Dash::dotted, 1.5f});
  b.series.push_back({"residual", x, r, 0, 2.0f, Dash::solid});
  b.hlines.push_back({0.01, "\u03b4 (drift)", 1, Dash::dashed, 1.5f});
  f.panels = {a, b};
  f.spans.push_back({20, 40, "attack"});
  f.markers.push_back({25, "alarm 25 s", Marker::Kind::alarm});
  f.markers.push_back({26, "", Marker::Kind::tick});
  f.markers.push_back({45, "\u03b5 = 0.02", Marker::Kind::change});
  f.inset = Inset{0, 5, 1, {}};
  f.text = {{"Title", "rich"}, {"Software", "tubeguard tests"}};
  return f;
}

// ---- background, size, theme ------------------------------------------------------------------

TEST(Render, BackgroundIsWhiteInTheLightTheme) {
  const Image img = R().draw(OnePanel());
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{
           {0, 0}, {img.width - 1, 0}, {0, img.height - 1}, {img.width - 1, img.height - 1}})
    EXPECT_EQ(At(img, x, y), kWhite) << "pixel (" << x << ", " << y << ")";
}

TEST(Render, DarkThemeHasADarkBackground) {
  Figure f = OnePanel();
  f.theme = Theme::dark;
  const Image img = R().draw(f);
  for (const auto& [x, y] : std::vector<std::pair<int, int>>{
           {0, 0}, {img.width - 1, 0}, {0, img.height - 1}, {img.width - 1, img.height - 1}}) {
    EXPECT_TRUE(Near(At(img, x, y), kDarkBackground, 1))
        << "pixel (" << x << ", " << y << "): expected " << kDarkBackground << ", got "
        << At(img, x, y);
  }
  EXPECT_NE(img.rgb, R().draw(OnePanel()).rgb) << "expected the dark theme to differ from light";
}

TEST(Render, ImageHasTheRequestedSize) {
  for (const auto& [w, h] : std::vector<std::pair<int, int>>{{333, 201}, {200, 150}, {64, 64}}) {
    const Image img = R().draw(OnePanel(w, h));
    EXPECT_EQ(img.width, w);
    EXPECT_EQ(img.height, h);
    EXPECT_EQ(img.rgb.size(), std::size_t(w) * h * 3) << w << " x " << h;
  }
}

TEST(Render, PngDecodesToTheDrawnImage) {
  const Figure f = Rich();
  const DecodedPng d = decode_png(R().png(f));
  EXPECT_EQ(d.image.width, f.width);
  EXPECT_EQ(d.image.height, f.height);
  EXPECT_TRUE(d.image.rgb == R().draw(f).rgb) << "expected the PNG to hold the drawn pixels";
}

TEST(Render, PlotFrameIsWhereTheLayoutPutsIt) {
  const Frame fr = FrameOf(OnePanel());
  ASSERT_TRUE(fr.found()) << "expected a frame around the plot area; " << fr;
  // 400 x 300, no title: the frame starts 12 px (the padding) from the top and leaves room for
  // tick labels and the axis label on the left and below.
  EXPECT_EQ(fr.top, 12) << fr;
  EXPECT_GT(fr.left, 40) << fr;
  EXPECT_LT(fr.right, 400 - 10) << fr;
  EXPECT_GT(fr.bottom, 200) << fr;
  EXPECT_LT(fr.bottom, 300 - 40) << fr;
}

// ---- what is drawn where ----------------------------------------------------------------------

TEST(Render, HorizontalLineIsDrawnAtTheRightRow) {
  Figure f = OnePanel();
  f.panels[0].hlines.push_back({0.75, "", 0, Dash::solid, 3.0f});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const double want = fr.py(0.75);
  const int x0 = fr.left + 2, x1 = fr.right - 2, inner = x1 - x0 + 1;
  double sum = 0;
  int rows = 0;
  for (int y = fr.top + 2; y <= fr.bottom - 2; ++y) {
    const int n = Count(img, x0, y, x1, y, [](Rgb p) { return Inked(p, kBlue); });
    if (n >= inner * 95 / 100) {
      sum += y + 0.5;
      ++rows;
    } else if (std::fabs(y + 0.5 - want) > 3) {
      EXPECT_EQ(n, 0) << "row " << y << ": expected no line colour " << want << " px away";
    }
  }
  ASSERT_GT(rows, 0) << "expected a row of " << kBlue << " across the plot near y " << want;
  EXPECT_LE(rows, 4) << "expected a 3 px line";
  EXPECT_NEAR(sum / rows, want, 1.5) << "expected the line at y = 0.75 of [0, 1]; " << fr;
  EXPECT_LT(want, fr.top + fr.height() / 2) << "expected y = 0.75 in the upper half";
}

TEST(Render, SeriesPassesThroughTheExpectedPixels) {
  Figure f = OnePanel();
  const std::vector<double> x = Linspace(0, 10, 501);
  std::vector<double> y;
  for (double t : x) y.push_back(0.5 + 0.3 * std::sin(t));
  f.panels[0].series.push_back(Line(x, y));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  for (double t = 0.5; t < 10; t += 1.0) {
    const double ex = fr.px(t), ey = fr.py(0.5 + 0.3 * std::sin(t));
    const int hits = Count(img, int(ex) - 2, int(ey) - 2, int(ex) + 2, int(ey) + 2,
                           [](Rgb p) { return Inked(p, kBlue, kWhite, 0.9); });
    EXPECT_GT(hits, 0) << "expected the series at x " << t << ", pixel (" << ex << ", " << ey
                       << "); got " << At(img, int(ex), int(ey));
    const int column = int(ex);
    for (int py = fr.top + 1; py < fr.bottom; ++py)
      if (std::fabs(py + 0.5 - ey) > 9) {
        EXPECT_FALSE(Inked(At(img, column, py), kBlue))
            << "pixel (" << column << ", " << py << "): expected no series colour "
            << std::fabs(py + 0.5 - ey) << " px from the line";
      }
  }
}

TEST(Render, DenseSeriesPassesThroughTheExpectedPixels) {
  // 20001 samples on about 330 pixel columns: drawn as per-column bands, not as a polyline.
  Figure f = OnePanel();
  const std::vector<double> x = Linspace(0, 10, 20001);
  std::vector<double> y;
  for (double t : x) y.push_back(0.5 + 0.3 * std::sin(t));
  f.panels[0].series.push_back(Line(x, y));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  for (double t = 0.5; t < 10; t += 1.0) {
    const double ex = fr.px(t), ey = fr.py(0.5 + 0.3 * std::sin(t));
    const int hits = Count(img, int(ex) - 2, int(ey) - 2, int(ex) + 2, int(ey) + 2,
                           [](Rgb p) { return Inked(p, kBlue, kWhite, 0.9); });
    EXPECT_GT(hits, 0) << "expected the series at x " << t << ", pixel (" << ex << ", " << ey
                       << "); got " << At(img, int(ex), int(ey));
    const int column = int(ex);
    for (int py = fr.top + 1; py < fr.bottom; ++py)
      if (std::fabs(py + 0.5 - ey) > 9) {
        EXPECT_FALSE(Inked(At(img, column, py), kBlue))
            << "pixel (" << column << ", " << py << "): expected no series colour "
            << std::fabs(py + 0.5 - ey) << " px from the line";
      }
  }
}

TEST(Render, DenseSeriesHasAGapWhereItIsNan) {
  Figure f = OnePanel();
  const std::vector<double> x = Linspace(0, 10, 20001);
  std::vector<double> y(x.size(), 0.5);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] > 3.5 && x[i] < 6.5) y[i] = std::numeric_limits<double>::quiet_NaN();
  f.panels[0].series.push_back(Line(x, y));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  auto ink_in_column = [&](double t) {
    const int c = int(fr.px(t));
    return Count(img, c, fr.top + 1, c, fr.bottom - 1, [](Rgb p) { return Inked(p, kBlue); });
  };
  EXPECT_EQ(ink_in_column(5.0), 0) << "expected a gap where the values are NaN";
  EXPECT_EQ(ink_in_column(4.0), 0);
  EXPECT_GE(ink_in_column(2.0), 2) << "expected the line before the gap";
  EXPECT_GE(ink_in_column(8.0), 2) << "expected the line after the gap";
}

TEST(Render, ShadingCoversTheSpanOnly) {
  Figure f = OnePanel();
  f.spans.push_back({4, 6, ""});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const Rgb span = SpanOverWhite();
  const int y0 = fr.top + 3, y1 = fr.bottom - 3, rows = y1 - y0 + 1;
  for (double t : {4.5, 5.5}) {
    const int c = int(fr.px(t));
    const int n = Count(img, c, y0, c, y1, [&](Rgb p) { return Near(p, span, 3); });
    EXPECT_GE(n, rows * 9 / 10) << "column " << c << " (x " << t << "): expected " << span
                                << " (the span over white); got " << At(img, c, (y0 + y1) / 2);
  }
  for (double t : {2.5, 7.5}) {
    const int c = int(fr.px(t));
    EXPECT_EQ(Count(img, c, y0, c, y1, [&](Rgb p) { return Near(p, span, 3); }), 0)
        << "column " << c << " (x " << t << "): expected no shading outside the span";
    EXPECT_GE(Count(img, c, y0, c, y1, [](Rgb p) { return p == kWhite; }), rows * 9 / 10)
        << "column " << c << " (x " << t << "): expected white";
  }
  // The span's edges, on a row free of grid lines.
  int row = (y0 + y1) / 2;
  while (row < y1 && !Near(At(img, int(fr.px(5.5)), row), span, 3)) ++row;
  int first = -1, last = -1;
  for (int x = fr.left + 1; x < fr.right; ++x)
    if (Near(At(img, x, row), span, 3)) {
      if (first < 0) first = x;
      last = x;
    }
  EXPECT_NEAR(first, fr.px(4), 2.0) << "expected the shading to start at x 4; row " << row;
  EXPECT_NEAR(last + 1, fr.px(6), 2.0) << "expected the shading to end at x 6; row " << row;
}

TEST(Render, ShadingIsDrawnInEveryPanel) {
  Figure f = OnePanel(300, 300);
  f.panels.resize(2);
  f.panels[1].ylim = {0.0, 1.0};
  f.spans.push_back({0, 10, ""});  // all of x
  const Image img = R().draw(f);
  const Rgb span = SpanOverWhite();
  // Two panels stacked: the centre of each half of the plot column is shaded.
  for (int y : {img.height / 4, img.height * 5 / 8})
    EXPECT_GT(Count(img, img.width / 2 - 5, y, img.width / 2 + 5, y,
                    [&](Rgb p) { return Near(p, span, 3); }),
              5)
        << "row " << y << ": expected shading";
}

TEST(Render, AlarmMarkerIsAVerticalLineAtItsTime) {
  Figure f = OnePanel();
  f.markers.push_back({3, "alarm 3 s", Marker::Kind::alarm});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int y0 = fr.top + 2, y1 = fr.bottom - 2, rows = y1 - y0 + 1;
  int best = -1, best_n = -1;
  for (int x = fr.left + 2; x <= fr.right - 2; ++x) {
    const int n = Count(img, x, y0, x, y1, [](Rgb p) { return Inked(p, kAlarm); });
    if (n > best_n) best = x, best_n = n;
    if (std::fabs(x + 0.5 - fr.px(3)) > 3) {
      EXPECT_EQ(n, 0) << "column " << x << ": expected no alarm colour away from x 3";
    }
  }
  EXPECT_NEAR(best + 0.5, fr.px(3), 1.5) << "expected the alarm line at x 3; " << fr;
  EXPECT_GE(best_n, rows * 95 / 100) << "expected the line to run the full height";
  // Its label sits above the plot, in the alarm colour.
  const int cx = int(fr.px(3));
  EXPECT_GT(Count(img, cx - 60, 0, cx + 60, fr.top - 1, [](Rgb p) { return Inked(p, kAlarm); }), 10)
      << "expected the label \"alarm 3 s\" above the plot near x 3";
}

TEST(Render, TickMarkerIsAShortMarkOnTheTopEdge) {
  Figure f = OnePanel();
  f.markers.push_back({7, "", Marker::Kind::tick});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int cx = int(fr.px(7));
  EXPECT_GE(
      Count(img, cx - 2, fr.top + 1, cx + 2, fr.top + 5, [](Rgb p) { return Inked(p, kAlarm); }), 4)
      << "expected a mark just below the top edge at x 7";
  EXPECT_EQ(Count(img, cx - 3, fr.top + 12, cx + 3, fr.bottom - 1,
                  [](Rgb p) { return Inked(p, kAlarm); }),
            0)
      << "expected the tick not to run down the panel";
}

TEST(Render, TicksCloseTogetherMergeIntoOneMark) {
  Figure f = OnePanel();
  for (int i = 0; i <= 50; ++i) f.markers.push_back({7.0 + 0.01 * i, "", Marker::Kind::tick});
  f.markers.push_back({2.0, "", Marker::Kind::tick});
  f.markers.push_back({4.0, "", Marker::Kind::tick});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int row = fr.top + 3;
  for (int x = int(fr.px(7.0)) + 1; x < int(fr.px(7.5)); ++x)
    EXPECT_TRUE(Inked(At(img, x, row), kAlarm))
        << "pixel (" << x << ", " << row << "): expected one mark from x 7 to 7.5; got "
        << At(img, x, row);
  for (double t : {2.0, 4.0})
    EXPECT_GT(Count(img, int(fr.px(t)) - 1, row, int(fr.px(t)) + 1, row,
                    [](Rgb p) { return Inked(p, kAlarm); }),
              0)
        << "expected a tick at x " << t;
  EXPECT_EQ(Count(img, int(fr.px(2.5)), row, int(fr.px(3.5)), row,
                  [](Rgb p) { return Inked(p, kAlarm); }),
            0)
      << "expected ticks far apart to stay apart";
}

TEST(Render, TitleIsDrawnAtTheTopCentre) {
  Figure f = OnePanel();
  f.title = "Tank levels";
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int cx = img.width / 2;
  const int dark =
      Count(img, cx - 40, 0, cx + 40, fr.top - 2, [](Rgb p) { return DarkNeutral(p, 120); });
  EXPECT_GT(dark, 30) << "expected title text above the plot at the centre";
  // (Left of the frame the top y tick label reaches above it.)
  EXPECT_EQ(Count(img, fr.left, 0, cx - 80, fr.top - 2, [](Rgb p) { return DarkNeutral(p, 120); }),
            0)
      << "expected a short title to stay near the centre";

  const Figure untitled = OnePanel();
  const Frame fu = FrameOf(untitled);
  const Image plain = R().draw(untitled);
  EXPECT_LT(fu.top, fr.top) << "expected the title to push the plot down";
  EXPECT_EQ(
      Count(plain, fu.left, 0, fu.right, fu.top - 2, [](Rgb p) { return DarkNeutral(p, 120); }), 0)
      << "expected nothing dark above the plot of a figure without a title";
}

TEST(Render, LegendBoxHoldsTheSeriesLabel) {
  Figure f = OnePanel();
  Series s = Line(Linspace(0, 10, 11), std::vector<double>(11, 0.1));
  s.label = "level h1";
  f.panels[0].series.push_back(s);
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  // The series runs along the bottom, so the legend goes to the top right corner.
  const int x0 = fr.left + fr.width() / 2, x1 = fr.right - 3;
  const int y0 = fr.top + 3, y1 = fr.top + int(fr.height() / 2);
  const Image img = R().draw(f);
  EXPECT_GT(Count(img, x0, y0, x1, y1, [](Rgb p) { return DarkNeutral(p, 120); }), 30)
      << "expected the label's text in the legend at the top right";
  EXPECT_GT(Count(img, x0, y0, x1, y1, [](Rgb p) { return Inked(p, kBlue); }), 20)
      << "expected the legend's line sample in the series colour";

  f.panels[0].series[0].label.clear();
  const Image bare = R().draw(f);
  EXPECT_EQ(Count(bare, x0, y0, x1, y1, [](Rgb p) { return DarkNeutral(p, 120); }), 0)
      << "expected no legend for a series without a label";
  EXPECT_EQ(Count(bare, x0, y0, x1, y1, [](Rgb p) { return Inked(p, kBlue); }), 0);
}

TEST(Render, PanelLegendCanBeTurnedOff) {
  Figure f = OnePanel();
  Series s = Line(Linspace(0, 10, 11), std::vector<double>(11, 0.1));
  s.label = "level h1";
  f.panels[0].series.push_back(s);
  f.panels[0].legend = false;
  Figure unlabelled = f;
  unlabelled.panels[0].series[0].label.clear();
  EXPECT_TRUE(R().draw(f).rgb == R().draw(unlabelled).rgb)
      << "expected legend = false to draw no legend";
}

TEST(Render, SpanLabelIsWrittenInsideTheSpan) {
  Figure f = OnePanel();
  f.spans.push_back({2, 8, "attack"});
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const int x0 = int(fr.px(2)), x1 = int(fr.px(8)), y0 = fr.top + 2, y1 = fr.top + 24;
  EXPECT_GT(Count(img, x0, y0, x1, y1, [](Rgb p) { return DarkNeutral(p, 150); }), 15)
      << "expected the label \"attack\" at the top of the span";
  EXPECT_EQ(Count(img, fr.left + 2, y0, x0 - 2, y1, [](Rgb p) { return DarkNeutral(p, 150); }), 0)
      << "expected no text left of the span";
  f.spans[0].label.clear();
  const Image bare = R().draw(f);
  EXPECT_EQ(Count(bare, x0, y0, x1, y1, [](Rgb p) { return DarkNeutral(p, 150); }), 0)
      << "expected no text in a span without a label";
}

// ---- anti-aliasing -----------------------------------------------------------------------------

// Per column of the plot: how many pixels are partly covered by the blue line (neither
// background nor full ink), and the column's summed coverage (the line's vertical thickness).
struct ColumnInk {
  int partial = 0;
  double sum = 0;
};
ColumnInk InkInColumn(const Image& img, const Frame& fr, int x) {
  ColumnInk c;
  for (int y = fr.top + 1; y < fr.bottom; ++y) {
    const double cov = Coverage(At(img, x, y), kBlue);
    c.sum += cov;
    if (cov > 0.05 && cov < 0.95) ++c.partial;
  }
  return c;
}

// Every seventh column of the plot: the blue stroke is `thickness` px thick (within `tol`), and
// most columns have partly covered pixels at its edges (anti-aliasing).
void ExpectAntiAliasedColumns(const Image& img, const Frame& fr, double thickness, double tol,
                              const char* what) {
  int columns = 0, smooth = 0;
  for (int x = fr.left + 10; x < fr.right - 10; x += 7) {
    const ColumnInk c = InkInColumn(img, fr, x);
    ++columns;
    smooth += c.partial >= 1;
    EXPECT_NEAR(c.sum, thickness, tol)
        << "column " << x << ": expected a " << thickness << " px " << what;
  }
  EXPECT_GE(smooth, columns * 3 / 4) << "expected partly covered pixels at the " << what
                                     << "'s edges (anti-aliasing) in most columns";
}

TEST(Render, SlantedLineHasPartlyCoveredEdgePixels) {
  // Sparse (a polyline of strokes): rising by about a pixel every four columns.
  Figure f = OnePanel();
  f.panels[0].series.push_back(Line({0.0, 10.0}, {0.3, 0.6}));
  f.panels[0].series[0].width = 2.0f;
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  ExpectAntiAliasedColumns(R().draw(f), fr, 2.0, 0.3, "line");
}

TEST(Render, DenseSeriesHasPartlyCoveredEdgePixels) {
  // Dense (drawn as a band of columns): a slow slope, so that its edges cross pixel rows.
  Figure f = OnePanel();
  const std::vector<double> x = Linspace(0, 10, 20001);
  std::vector<double> y;
  for (double t : x) y.push_back(0.3 + 0.03 * t);
  f.panels[0].series.push_back(Line(x, y));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  ExpectAntiAliasedColumns(R().draw(f), fr, 3.0, 0.5, "band");
}

TEST(Render, GridLinesOnPixelRowsAreSharp) {
  // Grid lines are 1 px wide and centred on pixel rows: each covers one row, fully, in the grid
  // colour, with no partly covered neighbours.
  const Figure f = OnePanel();
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  constexpr Rgb kGrid = Hex(0xE6E6E6);
  const int x = fr.left + int(fr.width() / 3);
  int lines = 0;
  for (int y = fr.top + 2; y < fr.bottom - 1; ++y) {
    const Rgb p = At(img, x, y);
    if (p == kWhite) continue;
    EXPECT_EQ(p, kGrid) << "pixel (" << x << ", " << y << "): expected white or the grid colour";
    EXPECT_EQ(At(img, x, y - 1), kWhite) << "row " << y - 1 << ": expected a sharp edge";
    EXPECT_EQ(At(img, x, y + 1), kWhite) << "row " << y + 1 << ": expected a sharp edge";
    ++lines;
  }
  EXPECT_GE(lines, 3) << "expected horizontal grid lines in column " << x;
}

TEST(Render, TextIsAntiAliased) {
  Figure f = OnePanel();
  f.title = "Tank levels";
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  int full = 0, partial = 0;
  const int cx = img.width / 2;
  for (int y = 0; y < fr.top - 2; ++y)
    for (int x = cx - 80; x <= cx + 80; ++x) {
      const double c = Coverage(At(img, x, y), kText);
      full += c > 0.95;
      partial += c > 0.1 && c < 0.9;
    }
  EXPECT_GT(full, 10) << "expected solid glyph pixels in the title";
  EXPECT_GT(partial, 10) << "expected partly covered glyph pixels (grey levels) in the title";
}

TEST(Render, DoubleScaleDrawsDoubleWidthLines) {
  // The line's width measured as the summed coverage of its colour down one column.
  auto width_at = [](double scale) {
    Figure f = OnePanel(400, 400);
    f.scale = scale;
    f.panels[0].hlines.push_back({0.5, "", 0, Dash::solid, 2.0f});
    const Image img = R().draw(f);
    const Frame fr = FindFrame(img, img.width / 2, img.height / 4);
    const int x = fr.left + int(fr.width() / 3);
    double w = 0;
    for (int y = fr.top + 1; y < fr.bottom; ++y) w += Coverage(At(img, x, y), kBlue);
    return w;
  };
  const double one = width_at(1.0), two = width_at(2.0);
  EXPECT_NEAR(one, 2.0, 0.35) << "expected a 2 pt line 2 px wide at scale 1";
  EXPECT_NEAR(two, 4.0, 0.35) << "expected a 2 pt line 4 px wide at scale 2";
}

// Bug: a vertical panel label longer than its panel is drawn centred on it at full length, so
// it runs into the neighbouring panels' labels (`tubeguard plot --panels
// levels,input,residual,cusum,attack --width 800 --height 600`: "residual ‖y − ref‖" overlaps
// "pump rate u"). It should be shrunk, clipped or elided to its panel's height.
TEST(Render, LongPanelLabelStaysBesideItsPanel) {
  Figure f = OnePanel(300, 300);
  f.panels.resize(2);
  f.panels[0].ylabel = "residual \u2016y \u2212 ref\u2016 of both tank levels";
  f.panels[1].ylabel = "";
  f.panels[1].ylim = {0.0, 1.0};
  const Image img = R().draw(f);
  // The lower panel's frame, found from a point in its middle.
  const Frame lower = FindFrame(img, img.width / 2, img.height * 5 / 8);
  ASSERT_TRUE(lower.found()) << lower;
  // Left of the tick labels only the axis label is drawn (x up to 12 px padding + 1.6 x 15 px).
  EXPECT_EQ(Count(img, 0, lower.top, 34, lower.bottom, [](Rgb p) { return DarkNeutral(p, 150); }),
            0)
      << "expected the upper panel's label not to reach beside the lower panel (rows " << lower.top
      << ".." << lower.bottom << ")";
}

TEST(Render, AnInsetWithoutRoomIsLeftOutAndThePanelStaysWhole) {
  Figure f = OnePanel(120, 90);
  f.inset = Inset{0, 5, 0, {}};
  Figure plain = OnePanel(120, 90);
  Image with, without;
  ASSERT_NO_THROW(with = R().draw(f));
  without = R().draw(plain);
  EXPECT_TRUE(with.rgb == without.rgb) << "expected no inset drawn in a 120x90 figure";
}

// ---- awkward data -----------------------------------------------------------------------------

TEST(Render, EmptySeriesDrawsNothing) {
  Figure f = OnePanel();
  f.panels[0].series.push_back(Line({}, {}));
  EXPECT_TRUE(R().draw(f).rgb == R().draw(OnePanel()).rgb)
      << "expected an empty series to leave the plot as it is";
}

TEST(Render, FigureWithNoDataAndNoLimitsRenders) {
  Figure f;
  f.width = 240;
  f.height = 180;
  f.panels.resize(2);
  f.panels[0].series.push_back({"empty", {}, {}});
  Image img;
  ASSERT_NO_THROW(img = R().draw(f));
  EXPECT_EQ(At(img, 0, 0), kWhite);
}

TEST(Render, NanValuesBreakTheLine) {
  Figure f = OnePanel();
  const std::vector<double> x = Linspace(0, 10, 101);
  std::vector<double> y(x.size(), 0.5);
  for (std::size_t i = 0; i < x.size(); ++i)
    if (x[i] > 3.5 && x[i] < 6.5) y[i] = std::numeric_limits<double>::quiet_NaN();
  f.panels[0].series.push_back(Line(x, y));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  auto ink_in_column = [&](double t) {
    const int c = int(fr.px(t));
    return Count(img, c, fr.top + 1, c, fr.bottom - 1, [](Rgb p) { return Inked(p, kBlue); });
  };
  EXPECT_EQ(ink_in_column(5.0), 0) << "expected a gap where the values are NaN";
  EXPECT_EQ(ink_in_column(4.5), 0);
  EXPECT_GE(ink_in_column(2.0), 2) << "expected the line before the gap";
  EXPECT_GE(ink_in_column(8.0), 2) << "expected the line after the gap";
}

TEST(Render, AllNanSeriesDrawsNothing) {
  Figure f = OnePanel();
  f.panels[0].series.push_back(
      Line(Linspace(0, 10, 50), std::vector<double>(50, std::numeric_limits<double>::quiet_NaN())));
  EXPECT_TRUE(R().draw(f).rgb == R().draw(OnePanel()).rgb);
}

TEST(Render, NanAndInfinityWithoutLimitsStillRender) {
  Figure f;
  f.width = 240;
  f.height = 180;
  Panel p;
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  p.series.push_back({"s", {0, 1, 2, 3, 4}, {nan, 1, inf, -inf, 2}});
  p.hlines.push_back({nan, "nan line"});
  f.panels.push_back(p);
  EXPECT_NO_THROW(R().draw(f));
}

TEST(Render, NanReferenceLineIsSkipped) {
  Figure f = OnePanel();
  f.panels[0].hlines.push_back({std::numeric_limits<double>::quiet_NaN(), "", 0});
  EXPECT_TRUE(R().draw(f).rgb == R().draw(OnePanel()).rgb);
}

TEST(Render, SingleSampleIsDrawnAsADot) {
  Figure f = OnePanel();
  f.panels[0].series.push_back(Line({5.0}, {0.5}));
  const Frame fr = FrameOf(f);
  ASSERT_TRUE(fr.found()) << fr;
  const Image img = R().draw(f);
  const double ex = fr.px(5), ey = fr.py(0.5);
  EXPECT_GT(Count(img, int(ex) - 2, int(ey) - 2, int(ex) + 2, int(ey) + 2,
                  [](Rgb p) { return Inked(p, kBlue, kWhite, 0.9); }),
            4)
      << "expected a dot at (" << ex << ", " << ey << ")";
  double n = 0, sx = 0, sy = 0;
  for (int y = fr.top; y <= fr.bottom; ++y)
    for (int x = fr.left; x <= fr.right; ++x) {
      const double c = Coverage(At(img, x, y), kBlue);
      n += c, sx += c * (x + 0.5), sy += c * (y + 0.5);
    }
  EXPECT_LE(n, 64) << "expected only a small dot";
  ASSERT_GT(n, 0);
  EXPECT_NEAR(sx / n, ex, 1.0) << "expected the dot centred on x 5";
  EXPECT_NEAR(sy / n, ey, 1.0) << "expected the dot centred on y 0.5";
}

TEST(Render, SingleSampleWithoutLimitsIsCentred) {
  Figure f;
  f.width = 300;
  f.height = 240;
  f.panels.emplace_back();
  f.panels[0].series.push_back(Line({42.0}, {3.0}));
  const Image img = R().draw(f);
  int n = 0;
  double sx = 0, sy = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x)
      if (Inked(At(img, x, y), kBlue)) sx += x + 0.5, sy += y + 0.5, ++n;
  ASSERT_GT(n, 0) << "expected the single sample drawn";
  Frame fr = FindFrame(img, img.width / 2, img.height / 2);
  ASSERT_TRUE(fr.found()) << fr;
  EXPECT_NEAR(sx / n, fr.left + fr.width() / 2, 2.0) << "expected the dot centred in x; " << fr;
  EXPECT_NEAR(sy / n, fr.top + fr.height() / 2, 2.0) << "expected the dot centred in y; " << fr;
}

TEST(Render, SeriesOutsideTheWindowDrawsNothing) {
  Figure f = OnePanel();
  f.panels[0].series.push_back(Line({20, 21, 22}, {0.5, 0.5, 0.5}));
  f.panels[0].series.push_back(Line({-5, -4}, {0.5, 0.5}));
  const Image img = R().draw(f);
  const Frame fr = FindFrame(img, img.width / 2, img.height / 2);
  // The sample nearest the window on either side is kept so that lines reach the frame; these
  // series lie wholly on one side, so that sample is a lone dot outside the plot.
  EXPECT_EQ(Count(img, fr.left + 2, fr.top + 2, fr.right - 2, fr.bottom - 2,
                  [](Rgb p) { return Inked(p, kBlue); }),
            0);
}

TEST(Render, SmallestFigureRenders) {
  Figure f = Rich(64, 64);
  f.panels.resize(1);
  f.inset.reset();
  Image img;
  ASSERT_NO_THROW(img = R().draw(f));
  EXPECT_EQ(img.width, 64);
}

TEST(Render, ManyPanelsRender) {
  Figure f = Rich(320, 800);
  f.panels.resize(12, f.panels[0]);
  EXPECT_NO_THROW(R().draw(f));
}

// ---- determinism ------------------------------------------------------------------------------

TEST(Render, SameFigureGivesTheSameBytes) {
  const Figure f = Rich();
  const std::string a = R().png(f), b = R().png(f);
  EXPECT_TRUE(a == b) << "expected identical PNG bytes from one renderer";
  Renderer fresh;
  EXPECT_TRUE(fresh.png(f) == a) << "expected identical PNG bytes from a new renderer";
}

TEST(Render, AnotherFigureInBetweenDoesNotChangeTheBytes) {
  const Figure f = Rich();
  Renderer r;
  const std::string before = r.png(f);
  Figure other = Rich(500, 420);
  other.theme = Theme::dark;
  other.scale = 1.7;  // new glyph sizes in the atlas, a new framebuffer size
  other.title = "\u00c5ngstr\u00f6m \u2016y\u2016 \u03b3";
  r.png(other);
  EXPECT_TRUE(r.png(f) == before)
      << "expected the bytes of a figure not to depend on what was drawn before";
}

TEST(Render, DestroyingARendererLeavesAnotherDrawing) {
  const Figure f = Rich();
  Renderer kept;
  const std::string before = kept.png(f);
  {
    Renderer gone;
    gone.png(f);
  }  // its context was current last; destroying it releases that, not kept's
  EXPECT_TRUE(kept.png(f) == before)
      << "expected the same bytes from a renderer after another one on its thread was destroyed";
}

TEST(Render, ConcurrentRenderersDrawIdenticalImages) {
  const Figure f = Rich();
  const std::string reference = R().png(f);
  constexpr int kThreads = 2, kRenders = 3;
  std::vector<std::vector<std::string>> out(kThreads);
  std::vector<std::string> errors(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t)
    threads.emplace_back([&, t] {
      try {
        Renderer r;
        for (int i = 0; i < kRenders; ++i) out[t].push_back(r.png(f));
      } catch (const std::exception& e) {
        errors[t] = e.what();
      }
    });
  for (std::thread& th : threads) th.join();
  for (int t = 0; t < kThreads; ++t) {
    EXPECT_EQ(errors[t], "") << "thread " << t;
    ASSERT_EQ(out[t].size(), std::size_t(kRenders)) << "thread " << t;
    for (int i = 0; i < kRenders; ++i)
      EXPECT_TRUE(out[t][i] == reference)
          << "thread " << t << ", render " << i << ": expected the single-threaded bytes ("
          << reference.size() << " bytes); got " << out[t][i].size() << " bytes";
  }
}

}  // namespace
}  // namespace tubeguard::render
