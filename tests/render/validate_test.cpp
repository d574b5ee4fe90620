// Tests of render::validate: a figure that cannot be drawn as described is refused with a
// RenderError whose field() names the offending parameter, before any OpenGL work.
#include <gtest/gtest.h>

#include <functional>
#include <limits>
#include <string>

#include "pixels.hpp"
#include "render/figure.hpp"
#include "render/render.hpp"

namespace tubeguard::render {
namespace {

using testing::OnePanel;

// The field validate() names for `f`, or "" when it accepts it.
std::string Refused(const Figure& f) {
  try {
    validate(f);
  } catch (const RenderError& e) {
    return e.field();
  }
  return "";
}

Figure With(const std::function<void(Figure&)>& change) {
  Figure f = OnePanel();
  change(f);
  return f;
}

TEST(Validate, AcceptsTheBaseFigure) { EXPECT_EQ(Refused(OnePanel()), ""); }

TEST(Validate, AcceptsTheLimitsThemselves) {
  EXPECT_EQ(Refused(With([](Figure& f) { f.width = kMinSide, f.height = kMinSide; })), "")
      << "expected 64 x 64 to be allowed";
  EXPECT_EQ(Refused(With([](Figure& f) { f.width = kMaxSide, f.height = 2048; })), "")
      << "expected 8192 x 2048 (the pixel limit) to be allowed";
  EXPECT_EQ(Refused(With([](Figure& f) { f.scale = kMinScale; })), "");
  EXPECT_EQ(Refused(With([](Figure& f) { f.scale = kMaxScale, f.height = 240; })), "");
}

TEST(Validate, WidthOutOfRangeNamesWidth) {
  for (int w : {0, -5, 10, kMinSide - 1, kMaxSide + 1, 100000})
    EXPECT_EQ(Refused(With([w](Figure& f) { f.width = w; })), "width") << "width " << w;
}

TEST(Validate, HeightOutOfRangeNamesHeight) {
  for (int h : {0, -1, kMinSide - 1, kMaxSide + 1})
    EXPECT_EQ(Refused(With([h](Figure& f) { f.height = h; })), "height") << "height " << h;
}

TEST(Validate, TooManyPixelsIsRefused) {
  EXPECT_EQ(Refused(With([](Figure& f) { f.width = kMaxSide, f.height = kMaxSide; })), "width")
      << "expected 8192 x 8192 to exceed the pixel limit";
  EXPECT_EQ(Refused(With([](Figure& f) { f.width = 4097, f.height = 4096; })), "width");
}

TEST(Validate, ScaleOutOfRangeNamesScale) {
  for (double s : {0.0, 0.49, 4.01, -1.0, std::numeric_limits<double>::quiet_NaN(),
                   std::numeric_limits<double>::infinity()})
    EXPECT_EQ(Refused(With([s](Figure& f) { f.scale = s; })), "scale") << "scale " << s;
}

TEST(Validate, NoPanelsNamesPanels) {
  EXPECT_EQ(Refused(With([](Figure& f) { f.panels.clear(); })), "panels");
}

TEST(Validate, MoreThanTwelvePanelsNamesPanels) {
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.height = 2000;
              f.panels.resize(13);
            })),
            "panels");
}

TEST(Validate, PanelsThatWouldBeTooShortNameHeight) {
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.height = 100;
              f.panels.resize(2);
            })),
            "height")
      << "expected 100 px to be too little for two panels";
}

TEST(Validate, BadTimeWindowNamesFrom) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  // A pair, not a structured binding: clang 14 cannot capture one.
  for (const auto& w :
       std::vector<std::pair<double, double>>{{1, 1}, {2, 1}, {nan, 1}, {0, inf}, {-inf, 0}})
    EXPECT_EQ(Refused(With([w](Figure& f) { f.xlim = w; })), "from")
        << "xlim [" << w.first << ", " << w.second << "]";
}

TEST(Validate, BadPanelLimitsNameThePanel) {
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.panels.resize(2);
              f.panels[1].ylim = {1.0, 0.0};
            })),
            "panels[1].ylim");
}

TEST(Validate, SeriesWithXAndYOfDifferentLengthsNamesThePanel) {
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.panels[0].series.push_back({"s", {0, 1, 2}, {0, 1}});
            })),
            "panels[0].series");
}

TEST(Validate, BadInsetNamesInset) {
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.inset = Inset{5, 1, 0, {}};
            })),
            "inset")
      << "expected t0 > t1 to be refused";
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.inset = Inset{1, 1, 0, {}};
            })),
            "inset")
      << "expected an empty window to be refused";
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.inset = Inset{0, std::numeric_limits<double>::quiet_NaN(), 0, {}};
            })),
            "inset");
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.inset = Inset{0, 1, 1, {}};
            })),
            "inset")
      << "expected host 1 of one panel to be refused";
  EXPECT_EQ(Refused(With([](Figure& f) { f.inset = Inset{0, 1, -1, {}}; })), "inset");
  EXPECT_EQ(Refused(With([](Figure& f) {
              f.inset = Inset{0, 1, 0, {0, 3}};
            })),
            "inset")
      << "expected a shown panel out of range to be refused";
  EXPECT_EQ(Refused(With([](Figure& f) { f.inset = Inset{0, 1, 0, {0}}; })), "");
}

TEST(Validate, TheMessageStartsWithTheField) {
  try {
    validate(With([](Figure& f) { f.width = 10; }));
    FAIL() << "expected width 10 to be refused";
  } catch (const RenderError& e) {
    const std::string what = e.what();
    EXPECT_EQ(what.rfind("width: ", 0), 0u) << "expected \"width: ...\"; got " << what;
    EXPECT_NE(what.find("10"), std::string::npos) << "expected the value in: " << what;
  }
}

TEST(Validate, MessageIsTheTextAfterTheField) {
  try {
    validate(With([](Figure& f) { f.scale = 9; }));
    FAIL() << "expected scale 9 to be refused";
  } catch (const RenderError& e) {
    EXPECT_EQ(e.field(), "scale");
    EXPECT_EQ(e.message(), "must be from 0.5 to 4");
    EXPECT_EQ(std::string(e.what()), e.field() + ": " + e.message());
  }
  const RenderError colon("inset", "must be T0:T1");
  EXPECT_EQ(colon.message(), "must be T0:T1") << "a colon in the message stays in it";
}

TEST(Validate, DrawRefusesWhatValidateRefuses) {
  try {
    testing::SharedRenderer().draw(With([](Figure& f) { f.height = 20; }));
    FAIL() << "expected draw to refuse height 20";
  } catch (const RenderError& e) {
    EXPECT_EQ(e.field(), "height");
  }
  EXPECT_THROW(testing::SharedRenderer().png(With([](Figure& f) { f.panels.clear(); })),
               RenderError);
}

}  // namespace
}  // namespace tubeguard::render
