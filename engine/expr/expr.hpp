// The expression language of model documents, its graph and its tape, with automatic
// differentiation: what lets a plant written as text be simulated and controlled with exact
// first and second derivatives, without generating or running any code.
//
// - Graph: a DAG of hash-consed nodes (the same operation on the same operands is one node), so
//   subexpressions shared within an equation, across equations and across integrator stages are
//   computed once. Arithmetic on constants only (+ - * /, negation, integer powers) is folded
//   as it is built (with the same operation, so the value is the one evaluation would give);
//   functions are not, as their value depends on the tape's domain rule.
// - parse(): text -> a node of a graph, names resolved by the caller (so an integrator stage can
//   parse the same equation again with the states bound to that stage's nodes).
// - Tape: the nodes reachable from some outputs, in topological order, flat. Its inputs are
//   `vars` (differentiated: a plant's x and u) and `consts` (not differentiated: parameters and
//   dt); an Evaluator binds the consts once and computes every node that depends on them alone
//   then, so a step pays only for what depends on x and u.
// - Evaluator: values; the Jacobian by reverse mode (one sweep per output); the Hessian of
//   sum_i w_i out_i by forward-over-reverse (per var, one tangent and one adjoint sweep over the
//   entries a second derivative in that direction can reach, listed when the tape is built).
//   Work arrays are sized once; value, jacobian and hessian at the same vars (compared bit by
//   bit) share one forward sweep and one computation of the partials.
//
// Grammar (ASCII; whitespace between tokens is ignored):
//   expr    := term (('+' | '-') term)*
//   term    := unary (('*' | '/') unary)*
//   unary   := ('-' | '+') unary | power
//   power   := primary ('^' unary)?          right-associative: -a^2 = -(a^2), a^-2 = a^(-2)
//   primary := number | name | name '(' expr (',' expr)* ')' | '(' expr ')'
//   number  := digits ['.' digits] [('e' | 'E') ['+' | '-'] digits]  (or '.' digits ...)
//   name    := [A-Za-z_][A-Za-z0-9_]*
// Functions (fixed arity): sqrt exp log sin cos tan tanh atan abs (1), pow min max (2).
// `pi` is a constant. a^n with n an integer constant (|n| <= 64) is an integer power (defined
// for every a); any other a^b is pow(a, b).
//
// Domains: sqrt, log and pow (non-integer exponent) need a positive argument (sqrt: >= 0). One
// rule says what happens past the edge, chosen per tape (Domain):
// - exact (the simulated plant): the argument is taken at the edge, max(a, 0): sqrt(max(a, 0)),
//   log(max(a, 0)) (= -inf at 0, which fails the run), pow(max(a, 0), b);
// - smooth (the controller's copy): the argument is max(a, 0) + kEdge, so f and its derivatives
//   stay finite where Ipopt's iterates may wander: sqrt(max(h, 0) + 1e-9) is the tanks' level
//   root, computed as h <= 0 ? sqrt(kEdge) : sqrt(h + kEdge).
// The rule is for what depends on a var: an expression of consts alone is evaluated exactly in
// either domain (it is never differentiated, and no iterate moves it).
// In both, every derivative with respect to a is 0 where a <= 0, at the edge itself too (past
// it the argument is a constant; at it the derivative from below is taken, which keeps the
// exact root's infinite slope at 0 out of a Jacobian). pow's derivative in b stays.
// abs, min and max: exact in the exact domain (at a tie min and max differentiate as their
// first operand); in the smooth domain abs(a) = sqrt(a^2 + s^2), max(a, b) = (a + b +
// abs(a - b)) / 2, min(a, b) = (a + b - abs(a - b)) / 2, with s the tape's smoothing (> 0;
// default kSmoothing). max and min are computed in the equal form that does not cancel, the
// larger (smaller) operand plus (minus) s^2 / (2 (abs(a - b) + |a - b|)).
//
// Evaluation applies the text's operations in the text's order, rounded one by one (the library
// is built without floating-point contraction): a*b + c is never an fma, a + b + c is (a + b) + c.
// a^n (powi) is computed by repeated squaring (a^2 = a*a, a^3 = a*(a*a)), a^-n as 1 / a^n. The
// reverse sweep goes from the last entry to the first with adjoints starting at 0, and for
// c = a*b adds adj(c)*b to adj(a) and adj(c)*a to adj(b); for c = a+b adj(c), for c = a-b
// -adj(c) to adj(b); for a function, adj(c)*f'(a). An adjoint or tangent of 0 contributes
// nothing whatever it meets, so an infinite partial off the path to an output (the exact root
// at a tiny level) does not make a NaN.
//
// Derivatives are those of the double function computed in double: where an intermediate's
// magnitude passes about 1e150 (or a nonzero one falls below 1e-150), a product of partials may
// under- or overflow and a derivative be lost (log's and div's second derivatives are taken a
// factor at a time there, which keeps the common case, one huge operand, but not every case).
// Models whose values stay within that range, every physical model in its units, are exact.
//
// Errors: parse() throws Error with the 1-based byte position of the offending token's start
// (the end of the text counts as the byte after it) and a message: "unknown function 'sqr'",
// "unknown name 'x'", "'pow' takes 2 arguments, not 1", "unexpected ')'", "unexpected end of
// expression", "unexpected character '#'", "malformed number '1.'", "number out of range" (a
// literal past a double's range, 1e999 or 1e-999: no literal is inf or NaN), "nesting deeper than
// 64" (at the token that opens the 65th level: '(' of a group or a call, a unary sign, '^'), "graph
// of more than N nodes" (at the token that made the node); with position 0: "expression longer than
// 65536 bytes", and from Tape "tape of N entries, more than M". Nothing recurses deeper than
// max_depth levels and nothing grows past the bounds.
#pragma once

#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace tubeguard::engine::expr {

inline constexpr double kEdge = 1e-9;
inline constexpr double kSmoothing = 1e-6;
inline constexpr int kMaxPowi = 64;  // |n| of an integer power a^n

// A parse or build error. position: the 1-based byte offset in the text where it was found (the
// start of the offending token), or 0 when it belongs to no text (a bound of the graph or tape).
class Error : public std::runtime_error {
 public:
  Error(int position, const std::string& message);
  int position() const { return position_; }
  const std::string& message() const { return message_; }

 private:
  int position_;
  std::string message_;
};

enum class Op : std::uint8_t {
  constant,
  var,    // a differentiated input
  param,  // a constant input
  add,
  sub,
  mul,
  div,
  neg,
  powi,  // a ^ n, n an integer held in the node
  pow,
  sqrt,
  exp,
  log,
  sin,
  cos,
  tan,
  tanh,
  atan,
  abs,
  min,
  max,
};

using Node = std::int32_t;

struct Bounds {
  std::size_t max_text = 65536;       // bytes of one expression
  int max_depth = 64;                 // nesting of parentheses, calls and unary operators
  std::size_t max_nodes = 1'000'000;  // nodes of a graph (the model checks its own 10,000)
};

class Graph {
 public:
  explicit Graph(Bounds bounds = {});
  ~Graph();
  Graph(Graph&&) noexcept;
  Graph& operator=(Graph&&) noexcept;

  Node constant(double value);
  Node var(int index);    // 0 <= index < the tape's n_vars
  Node param(int index);  // 0 <= index < the tape's n_consts
  // a, b: operand nodes (b unused for unary ops); n: the exponent of powi.
  Node apply(Op op, Node a, Node b = -1, int n = 0);

  std::size_t size() const;  // nodes so far
  const Bounds& bounds() const;

  struct Entry {
    Op op;
    int n;  // powi's exponent; var/param's index
    Node a, b;
    double value;  // constant's value
  };
  const Entry& at(Node node) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Resolves a name to a node of the graph, or nullopt if the name is unknown.
using Lookup = std::function<std::optional<Node>(std::string_view name)>;

// Parses `text` into `graph`. Throws Error with the position of: an unexpected character or end,
// a malformed number, an unknown name ("unknown name 'x'"), an unknown function ("unknown
// function 'sqr'"), a wrong number of arguments ("'pow' takes 2 arguments, not 1"), nesting past
// max_depth, a text past max_text, a graph past max_nodes.
Node parse(std::string_view text, Graph& graph, const Lookup& lookup);

enum class Domain { exact, smooth };

class Tape {
 public:
  // The nodes reachable from `outputs`, topologically sorted. Throws Error(0, ...) when they are
  // more than max_length, naming both numbers; std::invalid_argument for a var or param index
  // past n_vars or n_consts, an output that is no node, or a smoothing that is not > 0.
  // hessian_lists: build the per-direction lists that speed up hessian() (up to n_vars lists
  // of the tape's length: most of a large tape's memory); without them hessian() sweeps the
  // whole tape per direction, to the same values. A tape never differentiated twice (the
  // simulated plant's) does without.
  Tape(const Graph& graph, std::span<const Node> outputs, int n_vars, int n_consts, Domain domain,
       double smoothing = kSmoothing, std::size_t max_length = 100'000, bool hessian_lists = true);
  ~Tape();

  int n_vars() const;
  int n_consts() const;
  int n_outputs() const;
  std::size_t length() const;          // entries of the tape
  std::size_t varying_length() const;  // of them, those that depend on a var
  Domain domain() const;
  // Bytes it holds (its arrays' capacities and itself), and those one Evaluator of it holds:
  // figures of the arrays' sizes alone, so that a caller can bound what a tape costs before it
  // makes an evaluator.
  std::size_t memory_bytes() const;
  std::size_t evaluator_bytes() const;

 private:
  friend class Evaluator;
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// One user's evaluation of a tape (its work arrays). A Tape is immutable and may be shared by
// evaluators on several threads; an Evaluator is not thread-safe. No call allocates after the
// constructor. consts: n_consts values (else std::invalid_argument).
class Evaluator {
 public:
  Evaluator(std::shared_ptr<const Tape> tape, std::span<const double> consts);
  ~Evaluator();
  Evaluator(Evaluator&&) noexcept;

  // Binds new consts (n_consts values), as the constructor does.
  void bind(std::span<const double> consts);

  // out: n_outputs values.
  void value(const double* vars, double* out);
  // jac: n_outputs x n_vars, column-major (jac[v * n_outputs + o] = d out_o / d var_v); out may
  // be null.
  void jacobian(const double* vars, double* out, double* jac);
  // h: n_vars x n_vars, column-major and symmetric (both triangles), the Hessian of
  // sum_o weights[o] * out_o.
  void hessian(const double* vars, const double* weights, double* h);

  // Bytes of its work arrays (their capacities) and itself, the tape's aside: what
  // Tape::evaluator_bytes() says.
  std::size_t memory_bytes() const;

 private:
  friend class Tape;  // evaluator_bytes()
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace tubeguard::engine::expr
