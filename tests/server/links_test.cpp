// Every link an answer carries names a route of the table: the links of a session's
// description, of a run's answer, of a finished campaign's files and the Location of what a
// POST made, each built from its template in api/paths.hpp and followed through the service's
// own dispatch, in process (server_lib, no socket), answer 200.
#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <fstream>
#include <iterator>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "api/paths.hpp"
#include "server/log.hpp"
#include "server/service.hpp"
#include "tests/server/answer.hpp"

namespace tubeguard::server {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;
namespace paths = api::paths;

using test::Answer;

Response call(Service& s, const std::string& method, const std::string& target,
              const std::string& body = "") {
  Request req;
  req.method = method;
  const auto q = target.find('?');
  req.path = target.substr(0, q);
  if (q != std::string::npos) req.query = target.substr(q + 1);
  if (!body.empty()) {
    req.content_type = "application/json";
    req.body = body;
  }
  Answer a;
  s.handle(std::move(req), a.reply());
  Response r = a.get();
  if (r.stream) r.stream->close();  // a stream link: open is all it has to show
  return r;
}

// Follows a link: it is a route of the table, and what it names is there.
void expect_route(Service& s, const std::string& link, const std::string& what) {
  const Response r = call(s, "GET", link);
  EXPECT_EQ(r.status, 200) << what << " = " << link << " answers " << r.body;
}

std::string read_file(const std::string& path) {
  std::ifstream in(path);
  return {std::istreambuf_iterator<char>(in), {}};
}

ServiceOptions options() {
  ServiceOptions o;
  o.steppers = 1;
  o.campaigns.nice = 0;  // the test's own threads: a loaded machine would starve nice 19
  return o;
}

// Only what goes wrong is logged.
class Links : public ::testing::Test {
 protected:
  void SetUp() override { log::configure(log::Format::text, log::Level::error); }
};

const json kLive = {{"name", "links"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"pace", "manual"}};

TEST_F(Links, EverySessionLinkIsItsTemplateAndARoute) {
  Service s(options());
  const Response made = call(s, "POST", paths::sessions, kLive.dump());
  ASSERT_EQ(made.status, 201) << made.body;
  const std::string id = json::parse(made.body).at("id");
  bool located = false;
  for (const auto& [k, v] : made.headers)
    if (k == "Location") {
      located = true;
      EXPECT_EQ(v, paths::of(paths::session, id));
      expect_route(s, v, "Location");
    }
  EXPECT_TRUE(located) << "expected a Location header";

  const json d = json::parse(call(s, "GET", paths::of(paths::session, id)).body);
  const std::pair<const char*, const char*> expected[] = {{"self", paths::session},
                                                          {"commands", paths::session_commands},
                                                          {"samples", paths::session_samples},
                                                          {"result", paths::session_result},
                                                          {"alarms", paths::session_alarms},
                                                          {"stream", paths::session_stream}};
  ASSERT_EQ(d.at("links").size(), std::size(expected)) << d.dump();
  for (const auto& [name, tmpl] : expected) {
    ASSERT_TRUE(d["links"].contains(name)) << "expected links." << name << " in " << d.dump();
    EXPECT_EQ(d["links"][name], paths::of(tmpl, id)) << name;
    expect_route(s, d["links"][name], std::string("links.") + name);
  }
  s.shutdown();
}

TEST_F(Links, EveryRunLinkIsARoute) {
  Service s(options());
  const json run = {{"name", "links-run"}, {"plant", {{"x0", {0.8, 0.8}}}}, {"duration", 0.3}};
  const Response r = call(s, "POST", paths::runs, run.dump());
  ASSERT_EQ(r.status, 200) << r.body;
  const json body = json::parse(r.body);
  const std::string id = body.at("session");
  ASSERT_EQ(body.at("links").size(), 2u) << r.body;
  EXPECT_EQ(body["links"]["session"], paths::of(paths::session, id));
  EXPECT_EQ(body["links"]["samples"], paths::of(paths::session_samples, id) + "?format=csv");
  for (const auto& [name, link] : body["links"].items()) expect_route(s, link, "links." + name);
  s.shutdown();
}

TEST_F(Links, EveryFileOfAFinishedCampaignIsARoute) {
  Service s(options());
  json c = json::parse(read_file(TUBEGUARD_CAMPAIGN));
  c["base"]["duration"] = 0.5;
  c["grid"] = json::object();
  c["seeds"] = {{"from", 1}, {"count", 1}};
  const Response made = call(s, "POST", paths::campaigns, c.dump());
  ASSERT_EQ(made.status, 201) << made.body;
  const std::string id = json::parse(made.body).at("id");
  std::string location;
  for (const auto& [k, v] : made.headers)
    if (k == "Location") location = v;
  EXPECT_EQ(location, paths::of(paths::campaign, id));

  json d;
  for (int i = 0; i < 1200; ++i) {  // the runs take what they take; the state says when
    d = json::parse(call(s, "GET", paths::of(paths::campaign, id)).body);
    if (d.value("state", "") != "queued" && d.value("state", "") != "running") break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(d.value("state", ""), "finished") << d.dump();
  const json& files = d.at("files");
  EXPECT_EQ(files.at("runs_csv"), paths::of(paths::campaign_runs_csv, id));
  EXPECT_EQ(files.at("summary_csv"), paths::of(paths::campaign_summary_csv, id));
  EXPECT_EQ(files.at("summary_json"), paths::of(paths::campaign_summary_json, id));
  for (const char* name : {"runs_csv", "summary_csv", "summary_json"})
    expect_route(s, files[name], std::string("files.") + name);
  ASSERT_FALSE(files.at("figures").empty()) << d.dump();
  const std::string figure = paths::of(paths::campaign_figure, id) + "?name=";
  for (const auto& f : files["figures"]) {
    EXPECT_EQ(f.get<std::string>().rfind(figure, 0), 0u) << f;
    expect_route(s, f, "files.figures[]");
  }
  s.shutdown();
}

}  // namespace
}  // namespace tubeguard::server
