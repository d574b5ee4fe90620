// A figure described as plain data: panels of series sharing one x axis (time or any other
// quantity, linear or log10), shaded spans, vertical markers, reference lines and an optional
// zoomed inset. The renderer turns it into pixels; nothing here knows what the series mean.
#pragma once

#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tubeguard::render {

// A figure the renderer cannot draw as asked (size out of range, bad window, ...). `field` names
// the parameter, so that callers can point at the offending option; what() is
// "field: message".
class RenderError : public std::runtime_error {
 public:
  RenderError(std::string field, std::string message)
      : std::runtime_error(field + ": " + message),
        field_(std::move(field)),
        message_(std::move(message)) {}
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }

 private:
  std::string field_;
  std::string message_;
};

struct Color {
  float r = 0, g = 0, b = 0, a = 1;
  bool operator==(const Color&) const = default;
};

enum class Theme { light, dark };
enum class Dash { solid, dashed, dotted };
// What a series draws at each of its points.
enum class Shape { none, circle, square, triangle, diamond };

// Colour-blind-safe (Okabe-Ito); series and reference lines pick from it by index.
inline constexpr int kPaletteSize = 8;

struct Series {
  std::string label;
  // x ascending when a line is drawn (callers sort); a markers-only series (line = false) may
  // be in any order. NaN in y breaks the line and leaves the point's marker out.
  std::vector<double> x, y;
  int color = 0;       // palette index
  float width = 2.0f;  // in points (scaled by Figure::scale)
  Dash dash = Dash::solid;
  Shape marker = Shape::none;  // at every point with finite x and y
  float marker_size = 7.0f;    // across, in points (scaled by Figure::scale)
  bool hollow = false;         // open markers: a bound or an estimate, not a measured point
  bool line = true;            // false: markers and error bars only
  bool step = false;           // post-steps: y[i] holds from x[i] to x[i + 1] (an empirical CDF)
  // Vertical error bars from y_lo[i] to y_hi[i]: empty for none, else as long as x (NaN at a
  // point: no bar there). Initialised, so that brace initialisers may stop before them.
  std::vector<double> y_lo = {}, y_hi = {};
};

// A horizontal reference line across a panel (threshold, setpoint, brim).
struct HLine {
  double y = 0.0;
  std::string label;
  int color = 7;  // grey-ish by default
  Dash dash = Dash::dashed;
  float width = 1.5f;
};

struct Panel {
  std::string ylabel;  // with unit
  std::string title;   // boxed in the top-left corner (the legend keeps clear of it)
  std::vector<Series> series;
  std::vector<HLine> hlines;
  std::optional<std::pair<double, double>> ylim;  // automatic when absent
  bool legend = true;
  bool ylog = false;  // log10 y axis: its data, limits and reference lines must be positive
};

// A shaded interval of x in every panel (an attack window).
struct Span {
  double x0 = 0.0, x1 = 0.0;
  std::string label;
};

// A vertical line in every panel, labelled in the top one (an alarm, a parameter change), or
// for `tick` only a short mark on each panel's top edge (repeated alarms of one episode).
struct Marker {
  enum class Kind { alarm, change, tick };
  double x = 0.0;
  std::string label;
  Kind kind = Kind::alarm;
};

// A zoomed view of some panels' series over [x0, x1], drawn inside the host panel, with its
// window boxed on the host (the paper's Fig. 3 inset).
struct Inset {
  double x0 = 0.0, x1 = 0.0;
  int host = 0;
  std::vector<int> panels;  // whose series are shown; empty: the host's
};

struct Figure {
  std::string title;
  std::string caption;  // a line of small text under the title: how to read the figure
  std::string xlabel = "time [s]";
  std::vector<Panel> panels;
  std::vector<Span> spans;
  std::vector<Marker> markers;
  std::optional<std::pair<double, double>> xlim;  // automatic: the series' extent
  bool xlog = false;  // log10 x axis in every panel: x data and limits must be positive
  std::optional<Inset> inset;
  int width = 1600, height = 1200;  // pixels of the image
  double scale = 1.0;               // text and line size factor (2 for high-DPI)
  Theme theme = Theme::light;
  std::vector<std::pair<std::string, std::string>> text;  // PNG tEXt chunks (key, value)
};

inline constexpr int kMinSide = 64, kMaxSide = 8192;
inline constexpr long kMaxPixels = 4096L * 4096L;  // bounds memory: 4 bytes a pixel, twice
inline constexpr double kMinScale = 0.5, kMaxScale = 4.0;

// Throws RenderError when the figure cannot be drawn as described (a log axis with a value
// that is not positive names the series, reference line or limit holding it).
void validate(const Figure& figure);

}  // namespace tubeguard::render
