// The lists of api/openapi.yaml (and `tubeguard --help`) that copy tables above the api layer:
// its paths and their operations against the route table (server/routes.cpp), the plot's panels
// against report_panels() and the report's default options.
#include <gtest/gtest.h>

#include <algorithm>
#include <cctype>
#include <string>
#include <vector>

#include "report/figure.hpp"
#include "server/service.hpp"
#include "tests/api/document.hpp"

namespace tubeguard::server {
namespace {

namespace doc = tubeguard::documents;

const std::vector<std::string>& openapi() {
  static const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_OPENAPI);
  return lines;
}

std::vector<std::string> sorted(std::vector<std::string> v) {
  std::sort(v.begin(), v.end());
  return v;
}

std::string joined(const std::vector<std::string>& v, const std::string& by) {
  std::string out;
  for (const std::string& s : v) out += (out.empty() ? "" : by) + s;
  return out;
}

std::string upper(std::string s) {
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// "METHOD /path" of every operation of the document: the keys of each path that are methods.
std::vector<std::string> documented_operations() {
  static const std::vector<std::string> kMethods = {"get",  "put",     "post", "delete",
                                                    "head", "options", "patch"};
  const std::vector<std::string>& lines = openapi();
  const std::size_t paths = doc::find(lines, 0, 0, "paths:");
  std::vector<std::string> out;
  for (const std::string& p : doc::entries(lines, paths))
    for (const std::string& m : doc::entries(lines, doc::key(lines, paths, p)))
      if (std::find(kMethods.begin(), kMethods.end(), m) != kMethods.end())
        out.push_back(upper(m) + ' ' + p);
  return out;
}

TEST(Contract, OpenApiPathsAreTheRouteTable) {
  const std::vector<std::string> documented = documented_operations();
  ASSERT_FALSE(documented.empty()) << "no paths in openapi.yaml";
  ServiceOptions o;
  o.steppers = 1;
  const Service service(o);
  EXPECT_EQ(sorted(documented), sorted(service.operations()))
      << "openapi.yaml: " << joined(documented, ", ");
}

// The text of the plot operation's `panels` parameter, from its line to the next parameter.
std::vector<std::string> panels_parameter() {
  const std::vector<std::string>& lines = openapi();
  const std::size_t get =
      doc::path(lines, doc::find(lines, 0, 0, "paths:"), {"/v1/sessions/{id}/plot.png", "get"});
  const std::size_t first = doc::starting(lines, get, "        - name: panels");
  std::vector<std::string> out;
  for (std::size_t i = first; i != doc::npos && i < lines.size(); ++i) {
    if (i > first && lines[i].rfind("        - ", 0) == 0) break;
    out.push_back(doc::trimmed(lines[i]));
  }
  return out;
}

// The value of a "key: value" line of `text`, or "".
std::string value_of(const std::vector<std::string>& text, const std::string& key) {
  for (const std::string& l : text)
    if (l.rfind(key + ": ", 0) == 0) return l.substr(key.size() + 2);
  return "";
}

TEST(Contract, OpenApiPlotPanelsAreTheReportPanels) {
  const std::vector<std::string> text = panels_parameter();
  ASSERT_FALSE(text.empty()) << "no panels parameter of GET /v1/sessions/{id}/plot.png";
  EXPECT_EQ(value_of(text, "example"), joined(report::report_panels(), ","));
  EXPECT_EQ(value_of(text, "default"), joined(report::ReportOptions{}.panels, ","));
  // The description names them in prose: "from levels, input, ... and detectors (".
  const std::string prose = joined(text, " ");
  const std::size_t from = prose.find(" from "), end = prose.find(" (", from);
  ASSERT_NE(end, std::string::npos) << prose;
  std::string list = prose.substr(from + 6, end - from - 6);
  if (const std::size_t last = list.rfind(" and "); last != std::string::npos)
    list.replace(last, 5, ", ");
  EXPECT_EQ(list, joined(report::report_panels(), ", ")) << prose;
}

// `tubeguard --help` lists them for --panels: "from levels, input, ..., detectors (".
TEST(Contract, HelpPlotPanelsAreTheReportPanels) {
  const std::vector<std::string> lines = doc::read_lines(TUBEGUARD_HELP);
  const std::size_t first = doc::starting(lines, 0, "  --panels LIST");
  ASSERT_NE(first, doc::npos) << "no --panels in help.txt";
  std::string text;
  for (std::size_t i = first; i < lines.size() && text.find(" (") == std::string::npos; ++i)
    text += doc::trimmed(lines[i]) + ' ';
  const std::size_t from = text.find(" from "), end = text.find(" (", from);
  ASSERT_NE(end, std::string::npos) << text;
  EXPECT_EQ(text.substr(from + 6, end - from - 6), joined(report::report_panels(), ", ")) << text;
}

}  // namespace
}  // namespace tubeguard::server
