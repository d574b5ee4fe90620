#include "api/csv.hpp"

#include <charconv>

#include "engine/controller.hpp"

namespace tubeguard::api {
namespace {

void append(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

void append(std::string& out, long v) {
  char buf[24];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

// One name per component: "u" for a single input, "u1", "u2", ... for several.
void names(std::string& out, const char* stem, int n, bool suffix_single) {
  for (int i = 0; i < n; ++i) {
    out += ',';
    out += stem;
    if (n > 1 || suffix_single) out += std::to_string(i + 1);
  }
}

void values(std::string& out, const engine::Vec& v) {
  for (int i = 0; i < v.size(); ++i) {
    out += ',';
    append(out, v[i]);
  }
}

}  // namespace

std::string csv_header(int nx, int nu) {
  std::string h = "t";
  names(h, "x", nx, true);
  names(h, "y", nx, true);
  names(h, "u", nu, false);
  names(h, "u_applied", nu, false);
  names(h, "ref", nx, true);
  h += ",residual,cusum,alarm,slack";
  names(h, "ya", nx, true);
  names(h, "ua", nu, false);
  h += ",solver_status,iterations,attacks,tube,radius,delta,threshold";
  names(h, "setpoint", nx, true);
  h += '\n';
  return h;
}

void csv_row(const engine::Sample& s, std::string& out) {
  // t is already on the nanosecond grid (engine::step_time), so its shortest form is 59.3.
  append(out, s.t);
  values(out, s.x);
  values(out, s.y);
  values(out, s.u);
  values(out, s.u_applied);
  values(out, s.ref);
  out += ',';
  append(out, s.residual);
  out += ',';
  append(out, s.cusum);
  out += s.alarm ? ",1," : ",0,";
  append(out, s.slack);
  values(out, s.sensor_attack);
  values(out, s.actuator_attack);
  out += ',';
  out += engine::Nmpc::status_name(s.solver_status);
  out += ',';
  append(out, static_cast<long>(s.iterations));
  out += ',';
  append(out, static_cast<long>(s.attacks_active));
  out += s.tube_enabled ? ",1," : ",0,";
  append(out, s.radius);
  out += ',';
  append(out, s.delta);
  out += ',';
  append(out, s.threshold);
  values(out, s.setpoint);
  out += '\n';
}

}  // namespace tubeguard::api
