// The expression language (engine/expr/expr.hpp): the parser's precedence, folding and errors,
// the graph's sharing, every function in both domain rules, and the derivatives against central
// differences and exact polynomials.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "engine/expr/expr.hpp"

namespace tubeguard::engine::expr {
namespace {

// Names x0..x3 are vars, p0..p2 params; x and y are x0 and x1.
struct Model {
  Graph graph;
  explicit Model(Bounds bounds = {}) : graph(bounds) {}

  Lookup lookup() {
    return [this](std::string_view name) -> std::optional<Node> {
      if (name == "x") return graph.var(0);
      if (name == "y") return graph.var(1);
      if (name.size() == 2 && name[0] == 'x' && name[1] >= '0' && name[1] <= '3')
        return graph.var(name[1] - '0');
      if (name.size() == 2 && name[0] == 'p' && name[1] >= '0' && name[1] <= '2')
        return graph.param(name[1] - '0');
      return std::nullopt;
    };
  }
  Node parse(std::string_view text) { return expr::parse(text, graph, lookup()); }

  std::shared_ptr<const Tape> tape(std::vector<Node> outputs, Domain domain = Domain::exact,
                                   double smoothing = kSmoothing) {
    return std::make_shared<const Tape>(graph, outputs, 4, 3, domain, smoothing);
  }
};

const std::vector<double> kConsts{0.5, 2.0, -1.5};

// A value the compiler cannot see, so that std:: functions of it are libm's at run time (as the
// tape's are), not the compiler's correctly rounded constant.
double opaque(double x) {
  volatile double v = x;
  return v;
}

// The value of one expression at vars, in a domain.
double eval(std::string_view text, std::vector<double> vars, Domain domain = Domain::exact,
            std::vector<double> consts = kConsts) {
  Model m;
  const Node node = m.parse(text);
  vars.resize(4, 0.0);
  Evaluator e(m.tape({node}, domain), consts);
  double out = 0.0;
  e.value(vars.data(), &out);
  return out;
}

// The error parse() throws for text: "at N: message", or "no error".
std::string error_of(std::string_view text, Bounds bounds = {}) {
  Model m(bounds);
  try {
    m.parse(text);
  } catch (const Error& e) {
    return "at " + std::to_string(e.position()) + ": " + e.message();
  }
  return "no error";
}

TEST(ExprParse, PrecedenceAndAssociativityFollowTheGrammar) {
  EXPECT_EQ(eval("1 - 2 - 3", {}), -4.0);
  EXPECT_EQ(eval("8 / 4 / 2", {}), 1.0);
  EXPECT_EQ(eval("2 + 3 * 4", {}), 14.0);
  EXPECT_EQ(eval("(2 + 3) * 4", {}), 20.0);
  EXPECT_EQ(eval("2 ^ 3 ^ 2", {}), 512.0);  // right-associative
  EXPECT_EQ(eval("-2 ^ 2", {}), -4.0);      // -(2^2)
  EXPECT_EQ(eval("2 ^ -2", {}), 0.25);
  EXPECT_EQ(eval("- - 3", {}), 3.0);
  EXPECT_EQ(eval("+3", {}), 3.0);
  EXPECT_EQ(eval("x * y + x / y", {3.0, 2.0}), 7.5);
  EXPECT_EQ(eval(".5e1 + 1.25E-1 + 2e+0", {}), 7.125);
  EXPECT_DOUBLE_EQ(eval("pi", {}), std::numbers::pi);
}

TEST(ExprParse, LeftAssociativeSumsRoundInTheTextsOrder) {
  // (0.1 + 0.2) + 0.3 != 0.1 + (0.2 + 0.3) in doubles: the text's order is kept, with vars too.
  const double x = 0.1, y = 0.2, z = 0.3;
  EXPECT_EQ(eval("x0 + x1 + x2", {x, y, z}), (x + y) + z);
  EXPECT_EQ(eval("x0 + (x1 + x2)", {x, y, z}), x + (y + z));
  EXPECT_NE((x + y) + z, x + (y + z));
  EXPECT_EQ(eval("0.1 + 0.2 + 0.3", {}), (0.1 + 0.2) + 0.3);
}

TEST(ExprGraph, ArithmeticOnConstantsIsFoldedFunctionsAreNot) {
  Model m;
  const Node folded = m.parse("2 * 3 + 1");
  EXPECT_EQ(m.graph.at(folded).op, Op::constant);
  EXPECT_EQ(m.graph.at(folded).value, 7.0);
  const Node root = m.parse("sqrt(4)");
  EXPECT_EQ(m.graph.at(root).op, Op::sqrt);
  const Node neg = m.parse("-2");
  EXPECT_EQ(m.graph.at(neg).op, Op::constant);
  EXPECT_EQ(m.graph.at(neg).value, -2.0);
  // A param is not a constant: p0 * 2 stays an operation (computed when the consts are bound).
  EXPECT_EQ(m.graph.at(m.parse("p0 * 2")).op, Op::mul);
}

TEST(ExprGraph, TheSameSubexpressionIsOneNode) {
  Model m;
  const Node a = m.parse("sqrt(x) + sqrt(x)");
  const Graph::Entry& e = m.graph.at(a);
  EXPECT_EQ(e.a, e.b);
  // x, sqrt(x), the sum: 3 nodes.
  EXPECT_EQ(m.graph.size(), 3u);
  const std::size_t before = m.graph.size();
  EXPECT_EQ(m.parse("sqrt(x)+sqrt(x)"), a);
  EXPECT_EQ(m.graph.size(), before);
  // Different operand order is a different node (a+b and b+a would round alike, but the text
  // is kept as written).
  EXPECT_NE(m.parse("x + y"), m.parse("y + x"));
  // Constants are shared by their bits: 0 and -0 are two.
  EXPECT_EQ(m.graph.constant(1.5), m.graph.constant(1.5));
  EXPECT_NE(m.graph.constant(0.0), m.graph.constant(-0.0));
}

TEST(ExprTape, SharedNodesAreComputedOnceAcrossOutputs) {
  Model m;
  const Node a = m.parse("x0 + p0 * sqrt(x1)");
  const Node b = m.parse("x1 - p0 * sqrt(x1)");
  const auto tape = m.tape({a, b});
  // x0, x1, p0, sqrt(x1), p0*sqrt(x1), a, b.
  EXPECT_EQ(tape->length(), 7u);
  EXPECT_EQ(tape->varying_length(), 6u);  // all but p0
  EXPECT_EQ(tape->n_outputs(), 2);
}

TEST(ExprFunctions, EveryFunctionsValueInTheExactDomain) {
  const double x = opaque(0.7), y = opaque(-0.3);
  EXPECT_EQ(eval("sqrt(x)", {x}), std::sqrt(x));
  EXPECT_EQ(eval("exp(x)", {x}), std::exp(x));
  EXPECT_EQ(eval("log(x)", {x}), std::log(x));
  EXPECT_EQ(eval("sin(x)", {x}), std::sin(x));
  EXPECT_EQ(eval("cos(x)", {x}), std::cos(x));
  EXPECT_EQ(eval("tan(x)", {x}), std::tan(x));
  EXPECT_EQ(eval("tanh(x)", {x}), std::tanh(x));
  EXPECT_EQ(eval("atan(x)", {x}), std::atan(x));
  EXPECT_EQ(eval("abs(y)", {x, y}), 0.3);
  EXPECT_EQ(eval("pow(x, y)", {x, y}), std::pow(x, y));
  EXPECT_EQ(eval("x ^ y", {x, y}), std::pow(x, y));
  EXPECT_EQ(eval("min(x, y)", {x, y}), y);
  EXPECT_EQ(eval("max(x, y)", {x, y}), x);
  EXPECT_EQ(eval("x ^ 3", {x}), x * x * x);
  EXPECT_EQ(eval("x ^ 2", {x}), x * x);
  EXPECT_EQ(eval("x ^ 0", {x}), 1.0);
  EXPECT_EQ(eval("x ^ -1", {x}), 1.0 / x);
}

TEST(ExprFunctions, EveryFunctionsValueInTheSmoothDomain) {
  const auto s = Domain::smooth;
  const double x = opaque(0.7), y = opaque(-0.3), k = kSmoothing;
  EXPECT_EQ(eval("sqrt(x)", {x}, s), std::sqrt(x + kEdge));
  EXPECT_EQ(eval("log(x)", {x}, s), std::log(x + kEdge));
  EXPECT_EQ(eval("pow(x, y)", {x, y}, s), std::pow(x + kEdge, y));
  EXPECT_EQ(eval("exp(x)", {x}, s), std::exp(x));
  EXPECT_EQ(eval("sin(x)", {x}, s), std::sin(x));
  EXPECT_EQ(eval("abs(y)", {x, y}, s), std::sqrt(y * y + k * k));
  const double r = std::sqrt((x - y) * (x - y) + k * k);
  EXPECT_DOUBLE_EQ(eval("max(x, y)", {x, y}, s), (x + y + r) / 2.0);
  EXPECT_DOUBLE_EQ(eval("min(x, y)", {x, y}, s), (x + y - r) / 2.0);
  // In the form that does not cancel: x + k^2 / (2 (r + (x - y))).
  EXPECT_EQ(eval("max(x, y)", {x, y}, s), x + k * k / (2.0 * (r + (x - y))));
  EXPECT_EQ(eval("min(x, y)", {x, y}, s), y - k * k / (2.0 * (r + (x - y))));
  // The smaller operand keeps its digits beside a huge one, where (a + b - r) / 2 gives 0.
  EXPECT_NEAR(eval("min(x, y)", {3.25, 2.5e18}, s), 3.25, 1e-15);
  EXPECT_NEAR(eval("max(x, y)", {-2.5e18, 3.25}, s), 3.25, 1e-15);
  // Beside an infinite operand the other is exact, to its sign of zero.
  EXPECT_FALSE(std::signbit(eval("min(x, 1/0)", {0.0}, s)));
  EXPECT_TRUE(std::signbit(eval("min(x, 1/0)", {-0.0}, s)));
  // Integer powers are defined everywhere and take no domain rule.
  EXPECT_EQ(eval("y ^ 3", {x, y}, s), y * (y * y));
}

TEST(ExprFunctions, TheDomainRuleAtAndPastTheEdge) {
  const double inf = std::numeric_limits<double>::infinity();
  for (const double h : {0.0, -1e-12, -3.0}) {
    EXPECT_EQ(eval("sqrt(x)", {h}), 0.0) << h;
    EXPECT_EQ(eval("log(x)", {h}), -inf) << h;
    EXPECT_EQ(eval("pow(x, 2.5)", {h}), 0.0) << h;
    EXPECT_EQ(eval("sqrt(x)", {h}, Domain::smooth), std::sqrt(kEdge)) << h;
    EXPECT_EQ(eval("log(x)", {h}, Domain::smooth), std::log(kEdge)) << h;
    EXPECT_EQ(eval("x ^ 0.5", {h}, Domain::smooth), std::pow(kEdge, 0.5)) << h;
  }
}

TEST(ExprErrors, MessagesAndPositions) {
  EXPECT_EQ(error_of("1 + sqr(x)"), "at 5: unknown function 'sqr'");
  EXPECT_EQ(error_of("1 + z"), "at 5: unknown name 'z'");
  EXPECT_EQ(error_of("pow(x)"), "at 1: 'pow' takes 2 arguments, not 1");
  EXPECT_EQ(error_of("sqrt(x, y)"), "at 1: 'sqrt' takes 1 argument, not 2");
  EXPECT_EQ(error_of("(x))"), "at 4: unexpected ')'");
  EXPECT_EQ(error_of("x +"), "at 4: unexpected end of expression");
  EXPECT_EQ(error_of(""), "at 1: unexpected end of expression");
  EXPECT_EQ(error_of("x y"), "at 3: unexpected 'y'");
  EXPECT_EQ(error_of("x # y"), "at 3: unexpected character '#'");
  EXPECT_EQ(error_of("1e999"), "at 1: number out of range");
  EXPECT_EQ(error_of("x + 1."), "at 5: malformed number '1.'");
  EXPECT_EQ(error_of("2x"), "at 1: malformed number '2x'");
  EXPECT_EQ(error_of("sqrt + 1"), "at 1: 'sqrt' is a function: write sqrt(...)");
  EXPECT_EQ(error_of("sqrt()"), "at 6: unexpected ')'");
  EXPECT_EQ(error_of("nan"), "at 1: unknown name 'nan'");
  EXPECT_EQ(error_of("inf"), "at 1: unknown name 'inf'");
}

TEST(ExprErrors, NestingUpToMaxDepthParsesOneMoreFails) {
  const std::string ok = std::string(64, '(') + "x" + std::string(64, ')');
  EXPECT_EQ(error_of(ok), "no error");
  const std::string deep = std::string(65, '(') + "x" + std::string(65, ')');
  EXPECT_EQ(error_of(deep), "at 65: nesting deeper than 64");
  EXPECT_EQ(error_of(std::string(64, '-') + "x"), "no error");
  EXPECT_EQ(error_of(std::string(65, '-') + "x"), "at 65: nesting deeper than 64");
  // Megabytes of '(' stop at the bound, not at the stack's end.
  Bounds big;
  big.max_text = 4u << 20;
  EXPECT_EQ(error_of(std::string(4u << 20, '('), big), "at 65: nesting deeper than 64");
  EXPECT_EQ(error_of(std::string(4u << 20, '-'), big), "at 65: nesting deeper than 64");
}

TEST(ExprErrors, TextAndGraphBounds) {
  EXPECT_EQ(error_of(std::string(65536, '1')), "at 1: number out of range");
  EXPECT_EQ(error_of(std::string(65537, '1')), "at 0: expression longer than 65536 bytes");
  Bounds small;
  small.max_nodes = 3;
  EXPECT_EQ(error_of("x + y", small), "no error");  // x, y, x+y
  EXPECT_EQ(error_of("x + y + 1", small), "at 9: graph of more than 3 nodes");
}

TEST(ExprErrors, MoreMessagesAndPositions) {
  EXPECT_EQ(error_of("x, y"), "at 2: unexpected ','");
  EXPECT_EQ(error_of("x + \x01"), "at 5: unexpected byte 0x01");
  EXPECT_EQ(error_of("x + \xc3\xa9"), "at 5: unexpected byte 0xc3");
  EXPECT_EQ(error_of("max(x, y, 1)"), "at 1: 'max' takes 2 arguments, not 3");
  EXPECT_EQ(error_of("sqrt(x"), "at 7: unexpected end of expression");
  EXPECT_EQ(error_of("  )"), "at 3: unexpected ')'");
  EXPECT_EQ(error_of("1e-999"), "at 1: number out of range");
  EXPECT_EQ(error_of("1e"), "at 1: malformed number '1e'");
  EXPECT_EQ(error_of("1.5.2"), "at 1: malformed number '1.5.2'");
  const std::string name(100, 'q');
  EXPECT_EQ(error_of(name), "at 1: unknown name '" + std::string(40, 'q') + "...'");
  // '^' nests too: 64 of them in a chain parse, 65 do not.
  std::string chain = "x";
  for (int i = 0; i < 64; ++i) chain += "^x";
  EXPECT_EQ(error_of(chain), "no error");
  EXPECT_EQ(error_of(chain + "^x"),
            "at " + std::to_string(chain.size() + 1) + ": nesting deeper than 64");
  // A call is a level: 63 groups inside sqrt( ) parse, 64 do not.
  EXPECT_EQ(error_of("sqrt(" + std::string(63, '(') + "x" + std::string(63, ')') + ")"),
            "no error");
  EXPECT_EQ(error_of("sqrt(" + std::string(64, '(') + "x" + std::string(64, ')') + ")"),
            "at 69: nesting deeper than 64");
}

TEST(ExprGraph, NoIdentityIsSimplifiedAwayAndIntegerExponentsArePowi) {
  Model m;
  EXPECT_EQ(m.graph.at(m.parse("x * 1")).op, Op::mul);
  EXPECT_EQ(m.graph.at(m.parse("x + 0")).op, Op::add);
  const Node p = m.parse("x ^ 2.0");
  EXPECT_EQ(m.graph.at(p).op, Op::powi);
  EXPECT_EQ(m.graph.at(p).n, 2);
  EXPECT_EQ(m.graph.at(m.parse("x ^ (1 + 1)")).op, Op::powi);
  EXPECT_EQ(m.graph.at(m.parse("x ^ 65")).op, Op::pow);
  EXPECT_EQ(m.graph.at(m.parse("x ^ 0.5")).op, Op::pow);
  EXPECT_EQ(m.graph.at(m.parse("pow(x, 2)")).op, Op::pow);  // the function is the real power
  const Node folded = m.parse("2 ^ 10");
  EXPECT_EQ(m.graph.at(folded).op, Op::constant);
  EXPECT_EQ(m.graph.at(folded).value, 1024.0);
}

TEST(ExprGraph, MisuseIsAnInvalidArgument) {
  Model m;
  EXPECT_THROW(m.graph.apply(Op::add, 0, 5), std::invalid_argument);
  EXPECT_THROW(m.graph.apply(Op::var, 0), std::invalid_argument);
  EXPECT_THROW(m.graph.var(-1), std::invalid_argument);
  const Node x7 = m.graph.var(7);
  EXPECT_THROW(Tape(m.graph, std::vector<Node>{x7}, 4, 3, Domain::exact), std::invalid_argument);
  EXPECT_THROW(Tape(m.graph, std::vector<Node>{x7}, 8, 0, Domain::smooth, 0.0),
               std::invalid_argument);
}

TEST(ExprTape, AVarAfterAnOutputGetsNoStaleAdjoint) {
  Model m;
  // x0's output is on the tape before x1 exists: the Jacobian of output 0 in x1 must be 0 after
  // output 1's sweep has left x1's adjoint at 1.
  const Node a = m.parse("x0 * 2");
  const Node b = m.parse("x1 * 3 + x0");
  const auto tape = m.tape({a, b});
  Evaluator e(tape, kConsts);
  const double x[4] = {1, 2, 3, 4};
  double jac[8];
  for (int k = 0; k < 2; ++k) {
    e.jacobian(x, nullptr, jac);
    EXPECT_EQ(jac[0], 2.0);
    EXPECT_EQ(jac[1], 1.0);
    EXPECT_EQ(jac[2], 0.0);
    EXPECT_EQ(jac[3], 3.0);
  }
}

TEST(ExprTape, ValuesFollowTheVarsEvenInTheSameBuffer) {
  Model m;
  const auto tape = m.tape({m.parse("x0 * x1 + sqrt(x2)")});
  Evaluator e(tape, kConsts);
  double x[4] = {2, 3, 4, 0};
  double f = 0, jac[4], h[16];
  e.value(x, &f);
  EXPECT_EQ(f, 8.0);
  x[1] = 5;  // the same pointer, other contents
  e.value(x, &f);
  EXPECT_EQ(f, 12.0);
  e.jacobian(x, &f, jac);
  EXPECT_EQ(f, 12.0);
  EXPECT_EQ(jac[0], 5.0);
  const double w = 2.0;
  e.hessian(x, &w, h);
  EXPECT_EQ(h[1], 2.0);                         // d2/dx0dx1 of 2 (x0 x1 + ...)
  EXPECT_EQ(h[10], 2.0 * -0.25 / (2 * 2 * 2));  // of 2 sqrt(x2) at 4
  Evaluator moved(std::move(e));
  x[0] = 1;
  moved.value(x, &f);
  EXPECT_EQ(f, 7.0);
}

TEST(ExprDerivatives, ExactMinAndMaxAtATieDifferentiateAsTheirFirstOperand) {
  Model m;
  const auto tape = m.tape({m.parse("max(x0, x1)"), m.parse("min(x1, x0)"), m.parse("abs(x2)")});
  Evaluator e(tape, kConsts);
  const double x[4] = {1.5, 1.5, 0.0, 0.0};
  double f[3], jac[12];
  e.jacobian(x, f, jac);
  EXPECT_EQ(jac[0], 1.0);  // d max / d x0
  EXPECT_EQ(jac[3], 0.0);  // d max / d x1
  EXPECT_EQ(jac[1], 0.0);  // d min(x1, x0) / d x0
  EXPECT_EQ(jac[4], 1.0);  // d min / d x1
  EXPECT_EQ(jac[8], 0.0);  // d abs / d x2 at 0
}

// A tape with more (var, entry) pairs than the per-direction lists are built for: the
// Hessian sweeps everything and is the same.
TEST(ExprDerivatives, ALargeTapesHessianWithoutDirectionLists) {
  constexpr int kN = 1200;
  Graph g;
  Node sum = g.apply(Op::mul, g.var(0), g.var(1));
  for (int i = 1; i + 1 < kN; ++i)
    sum = g.apply(Op::add, sum, g.apply(Op::mul, g.var(i), g.var(i + 1)));
  const std::vector<Node> out{sum};
  const auto tape = std::make_shared<const Tape>(g, out, kN, 0, Domain::exact);
  ASSERT_GT(static_cast<std::size_t>(kN) * tape->varying_length(), std::size_t{1} << 22);
  Evaluator e(tape, std::vector<double>{});
  std::vector<double> x(kN, 1.0), h(static_cast<std::size_t>(kN) * kN);
  const double w = 3.0;
  e.hessian(x.data(), &w, h.data());
  int wrong = 0;
  for (int i = 0; i < kN; ++i)
    for (int j = 0; j < kN; ++j)
      wrong += h[static_cast<std::size_t>(i) * kN + j] != (std::abs(i - j) == 1 ? 3.0 : 0.0);
  EXPECT_EQ(wrong, 0);
}

// The lists only skip work: a tape built without them gives the same Hessian.
TEST(ExprDerivatives, TheHessianListsOnlySkipWork) {
  Graph g;
  const Node x = g.var(0), y = g.var(1), z = g.var(2);
  Node f = g.apply(Op::mul, g.apply(Op::sin, g.apply(Op::mul, x, y)), g.apply(Op::exp, z));
  f = g.apply(Op::add, f, g.apply(Op::div, g.apply(Op::sqrt, y), g.apply(Op::add, x, z)));
  const Node h2 = g.apply(Op::powi, g.apply(Op::log, g.apply(Op::add, y, z)), -1, 3);
  const std::vector<Node> out{f, h2};
  Evaluator with(std::make_shared<const Tape>(g, out, 3, 0, Domain::smooth), {});
  Evaluator without(
      std::make_shared<const Tape>(g, out, 3, 0, Domain::smooth, kSmoothing, 100'000, false), {});
  const double v[] = {0.7, 1.3, 0.4}, w[] = {2.0, -0.5};
  double a[9], b[9];
  with.hessian(v, w, a);
  without.hessian(v, w, b);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(a[i], b[i]) << i;
}

TEST(ExprTape, TheTapeLengthBoundAtItsLimit) {
  Model m;
  // x * y * y * ... (10 products): x, y and the products.
  Node node = m.parse("x");
  for (int i = 0; i < 10; ++i) node = m.graph.apply(Op::mul, node, m.graph.var(1));
  const std::vector<Node> out{node};
  const Tape full(m.graph, out, 4, 3, Domain::exact, kSmoothing, 12);  // x, y, 10 products
  EXPECT_EQ(full.length(), 12u);
  try {
    const Tape over(m.graph, out, 4, 3, Domain::exact, kSmoothing, 11);
    ADD_FAILURE() << "a tape of 12 entries passed a bound of 11";
  } catch (const Error& e) {
    EXPECT_EQ(e.position(), 0);
    EXPECT_EQ(e.message(), "tape of 12 entries, more than 11");
  }
}

TEST(ExprTape, ConstsAreBoundOnceAndConstOnlyNodesAreNotVarying) {
  Model m;
  const Node f = m.parse("x * sqrt(p0 * p1) + exp(p2) * y");
  const auto tape = m.tape({f});
  // Const-only: p0, p1, p0*p1, sqrt, p2, exp; varying: x, y, x*sqrt, exp*y, the sum.
  EXPECT_EQ(tape->length(), 11u);
  EXPECT_EQ(tape->varying_length(), 5u);
  Evaluator e(tape, kConsts);
  const double vars[4] = {2.0, 3.0, 0.0, 0.0};
  double out = 0.0;
  e.value(vars, &out);
  EXPECT_EQ(out, 2.0 * std::sqrt(0.5 * 2.0) + std::exp(-1.5) * 3.0);
  const std::vector<double> other{2.0, 8.0, 0.0};
  e.bind(other);
  e.value(vars, &out);  // the same vars: the new consts must still be seen
  EXPECT_EQ(out, 2.0 * 4.0 + 1.0 * 3.0);
  double jac[4];
  e.jacobian(vars, nullptr, jac);
  EXPECT_EQ(jac[0], 4.0);
  EXPECT_EQ(jac[1], 1.0);
  EXPECT_EQ(jac[2], 0.0);
  EXPECT_THROW(e.bind(std::vector<double>{1.0}), std::invalid_argument);
}

TEST(ExprTape, AConstOnlyOutputHasAZeroJacobian) {
  Model m;
  const auto tape = m.tape({m.parse("p1 * 3"), m.parse("x1")});
  Evaluator e(tape, kConsts);
  const double vars[4] = {1.0, 2.0, 3.0, 4.0};
  double out[2], jac[8], h[16];
  e.jacobian(vars, out, jac);
  EXPECT_EQ(out[0], 6.0);
  EXPECT_EQ(out[1], 2.0);
  const double want[8] = {0, 0, 0, 1, 0, 0, 0, 0};
  for (int i = 0; i < 8; ++i) EXPECT_EQ(jac[i], want[i]) << i;
  const double w[2] = {1.0, 1.0};
  e.hessian(vars, w, h);
  for (int i = 0; i < 16; ++i) EXPECT_EQ(h[i], 0.0) << i;
}

// The coupled tanks' step as the compiled plant computes it (tests/engine/reference_plants.cpp):
// the tape must give the same bits, value and Jacobian.
TEST(ExprDerivatives, TheTanksStepMatchesTheCompiledPlantToTheBit) {
  Model m;
  // vars: h1, h2, u; params: alpha1, alpha2, dt.
  auto lookup = [&m](std::string_view name) -> std::optional<Node> {
    if (name == "h1") return m.graph.var(0);
    if (name == "h2") return m.graph.var(1);
    if (name == "u") return m.graph.var(2);
    if (name == "alpha1") return m.graph.param(0);
    if (name == "alpha2") return m.graph.param(1);
    if (name == "dt") return m.graph.param(2);
    return std::nullopt;
  };
  const std::vector<Node> out{parse("h1 + dt*(alpha1*u - alpha2*sqrt(h1))", m.graph, lookup),
                              parse("h2 + dt*alpha2*(sqrt(h1) - sqrt(h2))", m.graph, lookup)};
  const auto tape = std::make_shared<const Tape>(m.graph, out, 3, 3, Domain::smooth);
  const double a1 = 1.75, a2 = 0.1544, dt = 0.1;
  Evaluator e(tape, std::vector<double>{a1, a2, dt});
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> level(-0.05, 1.2), pump(0.0, 1.0);
  for (int k = 0; k < 200; ++k) {
    const double x[3] = {level(rng), level(rng), pump(rng)};
    auto root = [](double h) { return h <= 0.0 ? std::sqrt(kEdge) : std::sqrt(h + kEdge); };
    auto droot = [&](double h) { return h <= 0.0 ? 0.0 : 0.5 / root(h); };
    const double s1 = root(x[0]), s2 = root(x[1]), d1 = droot(x[0]), d2 = droot(x[1]);
    double f[2], jac[6];
    e.jacobian(x, f, jac);
    EXPECT_EQ(f[0], x[0] + dt * (a1 * x[2] - a2 * s1));
    EXPECT_EQ(f[1], x[1] + dt * a2 * (s1 - s2));
    EXPECT_EQ(jac[0], 1.0 - dt * a2 * d1);
    EXPECT_EQ(jac[1], dt * a2 * d1);
    EXPECT_EQ(jac[2], 0.0);
    EXPECT_EQ(jac[3], 1.0 - dt * a2 * d2);
    EXPECT_EQ(jac[4], dt * a1);
    EXPECT_EQ(jac[5], 0.0);
    // And the Hessian of the Lagrangian to rounding.
    const double lambda[2] = {0.3, -1.1};
    double h[9];
    e.hessian(x, lambda, h);
    auto d2root = [&](double hh) {
      const double s = root(hh);
      return hh <= 0.0 ? 0.0 : -0.25 / (s * s * s);
    };
    EXPECT_NEAR(h[0], dt * a2 * d2root(x[0]) * (lambda[1] - lambda[0]),
                1e-12 * (1 + std::fabs(h[0])));
    EXPECT_NEAR(h[4], -dt * a2 * d2root(x[1]) * lambda[1], 1e-12 * (1 + std::fabs(h[4])));
    for (const int i : {1, 2, 3, 5, 6, 7, 8}) EXPECT_EQ(h[i], 0.0) << i;
  }
}

TEST(ExprDerivatives, PolynomialsAreDifferentiatedExactly) {
  Model m;
  const std::vector<Node> out{m.parse("x^3 + 2*x*y - y^2 + x0*x2*x3"),
                              m.parse("(x - 1)*(y + 2)*x3 - x2^4 / 4")};
  const auto tape = m.tape(out);
  Evaluator e(tape, kConsts);
  const double x = 3, y = -2, z = 5, w = 7;
  const double v[4] = {x, y, z, w};
  double f[2], jac[8];
  e.jacobian(v, f, jac);
  EXPECT_EQ(f[0], 27 - 12 - 4 + 105);
  EXPECT_EQ(f[1], 0 - 625.0 / 4);
  const double want_jac[8] = {3 * x * x + 2 * y + z * w,
                              (y + 2) * w,  // d/dx
                              2 * x - 2 * y,
                              (x - 1) * w,  // d/dy
                              x * w,
                              -z * z * z,  // d/dz
                              x * z,
                              (x - 1) * (y + 2)};  // d/dw
  for (int i = 0; i < 8; ++i) EXPECT_EQ(jac[i], want_jac[i]) << i;
  const double lambda[2] = {2.0, -3.0};
  double h[16];
  e.hessian(v, lambda, h);
  // 2 * H(f0) - 3 * H(f1), column-major.
  const double want[16] = {2 * 6 * x,
                           2 * 2 - 3 * w,
                           2 * w,
                           2 * z - 3 * (y + 2),
                           2 * 2 - 3 * w,
                           2 * -2.0,
                           0,
                           -3 * (x - 1),
                           2 * w,
                           0,
                           -3 * -3 * z * z,
                           2 * x,
                           2 * z - 3 * (y + 2),
                           -3 * (x - 1),
                           2 * x,
                           0};
  for (int i = 0; i < 16; ++i) EXPECT_EQ(h[i], want[i]) << i;
}

TEST(ExprDerivatives, IntegerPowersAreDefinedEverywhere) {
  Model m;
  const auto tape = m.tape({m.parse("x^3"), m.parse("x^-2"), m.parse("x^0"), m.parse("x^1")});
  Evaluator e(tape, kConsts);
  for (const double x : {-2.0, -0.5, 0.5, 3.0}) {
    const double v[4] = {x, 0, 0, 0};
    double f[4], jac[16];
    e.jacobian(v, f, jac);
    EXPECT_EQ(f[0], x * (x * x));
    EXPECT_EQ(f[1], 1.0 / (x * x));
    EXPECT_EQ(f[2], 1.0);
    EXPECT_EQ(f[3], x);
    EXPECT_EQ(jac[0], 3 * (x * x));
    EXPECT_EQ(jac[1], -2 * (1.0 / (x * (x * x))));
    EXPECT_EQ(jac[2], 0.0);
    EXPECT_EQ(jac[3], 1.0);
  }
}

TEST(ExprDerivatives, PastTheEdgeTheDerivativeIsZeroInBothDomains) {
  for (const Domain d : {Domain::exact, Domain::smooth}) {
    Model m;
    const auto tape = m.tape({m.parse("sqrt(x)"), m.parse("log(x)"), m.parse("pow(x, 1.5)")}, d);
    Evaluator e(tape, kConsts);
    for (const double x : {0.0, -1e-300, -2.0}) {
      const double v[4] = {x, 0, 0, 0};
      double f[3], jac[12], h[16];
      e.jacobian(v, f, jac);
      for (int o = 0; o < 3; ++o) EXPECT_EQ(jac[o], 0.0) << o << " at " << x;
      const double w[3] = {1, 1, 1};
      e.hessian(v, w, h);
      EXPECT_EQ(h[0], 0.0);
    }
    // Just inside, the derivatives are the function's own.
    const double v[4] = {0.25, 0, 0, 0};
    double f[3], jac[12];
    e.jacobian(v, f, jac);
    const double t = d == Domain::smooth ? 0.25 + kEdge : 0.25;
    EXPECT_EQ(jac[0], 0.5 / std::sqrt(t));
    EXPECT_EQ(jac[1], 1.0 / t);
    EXPECT_DOUBLE_EQ(jac[2], 1.5 * std::sqrt(t));
  }
}

// Random expressions of every operation, over points where they are smooth: the Jacobian
// against central differences of the values, the Hessian against central differences of the
// Jacobian.
class RandomExpr {
 public:
  explicit RandomExpr(std::uint64_t seed) : rng_(seed) {}
  std::string make(int depth) {
    if (depth == 0 || pick(4) == 0) return leaf();
    const std::string a = make(depth - 1), b = make(depth - 1);
    switch (pick(19)) {
      case 0:
        return "(" + a + " + " + b + ")";
      case 1:
        return "(" + a + " - " + b + ")";
      case 2:
        return a + " * " + b;
      case 3:
        return "(" + a + ") / (2 + cos(" + b + "))";
      case 4:
        return "-" + a;
      case 5:
        return "(" + a + ")^" + std::to_string(static_cast<int>(pick(7)) - 2);
      case 6:
        return "pow(1.5 + sin(" + a + "), " + b + ")";
      case 7:
        return "sqrt(3 + " + a + ")";
      case 8:
        return "exp(sin(" + a + "))";
      case 9:
        return "log(2.5 + tanh(" + a + "))";
      case 10:
        return "sin(" + a + ")";
      case 11:
        return "cos(" + a + ")";
      case 12:
        return "tan(0.5 * tanh(" + a + "))";
      case 13:
        return "tanh(" + a + ")";
      case 14:
        return "atan(" + a + ")";
      case 15:
        return "abs(" + a + ")";
      case 16:
        return "min(" + a + ", " + b + ")";
      case 17:
        return "max(" + a + ", " + b + ")";
      default:
        return "(" + a + ")^(0.5 + p0)";
    }
  }
  std::uint64_t pick(std::uint64_t n) { return rng_() % n; }
  double uniform(double lo, double hi) {
    return std::uniform_real_distribution<double>(lo, hi)(rng_);
  }

 private:
  std::mt19937_64 rng_;
  std::string leaf() {
    static const char* names[] = {"x0", "x1", "x2", "x3", "p0", "p1", "p2", "0.7", "1.3", "2"};
    return names[pick(10)];
  }
};

TEST(ExprDerivatives, RandomExpressionsAgreeWithCentralDifferences) {
  RandomExpr gen(20261224);
  int checked = 0;
  for (int k = 0; k < 400; ++k) {
    const Domain domain = k % 2 ? Domain::smooth : Domain::exact;
    Model m;
    std::vector<Node> out;
    std::string texts;
    for (int o = 0; o < 2; ++o) {
      const std::string text = gen.make(4);
      texts += text + " ; ";
      out.push_back(m.parse(text));
    }
    const auto tape = m.tape(out, domain, 0.05);
    Evaluator e(tape, kConsts);
    double x[4];
    for (double& v : x) v = gen.uniform(0.2, 1.8);
    double f[2], jac[8], h[16];
    const double w[2] = {gen.uniform(-2, 2), gen.uniform(-2, 2)};
    e.jacobian(x, f, jac);
    e.hessian(x, w, h);
    if (!std::isfinite(f[0]) || !std::isfinite(f[1]) || std::fabs(f[0]) + std::fabs(f[1]) > 1e4)
      continue;
    bool smooth_here = true;
    double fd_jac[8], fd_h[16];
    for (int v = 0; v < 4; ++v) {
      const double step = 1e-5;
      double xp[4], xm[4], fp[2], fm[2], jp[8], jm[8];
      std::copy(x, x + 4, xp);
      std::copy(x, x + 4, xm);
      xp[v] += step;
      xm[v] -= step;
      e.jacobian(xp, fp, jp);
      e.jacobian(xm, fm, jm);
      for (int o = 0; o < 2; ++o) fd_jac[v * 2 + o] = (fp[o] - fm[o]) / (2 * step);
      for (int u = 0; u < 4; ++u) {
        const double gp = w[0] * jp[u * 2] + w[1] * jp[u * 2 + 1];
        const double gm = w[0] * jm[u * 2] + w[1] * jm[u * 2 + 1];
        fd_h[v * 4 + u] = (gp - gm) / (2 * step);
      }
      // A kink of exact abs/min/max between the two points: not a place to compare.
      for (int i = 0; i < 8; ++i)
        if (std::fabs(jp[i] - jm[i]) > 1e-2 * (1 + std::fabs(jac[i]))) smooth_here = false;
    }
    if (!smooth_here) continue;
    ++checked;
    for (int i = 0; i < 8; ++i)
      EXPECT_NEAR(jac[i], fd_jac[i], 1e-6 * (1 + std::fabs(jac[i]))) << texts << " jac " << i;
    for (int i = 0; i < 16; ++i)
      EXPECT_NEAR(h[i], fd_h[i], 1e-5 * (1 + std::fabs(h[i]))) << texts << " h " << i;
    for (int i = 0; i < 4; ++i)
      for (int j = 0; j < 4; ++j) EXPECT_EQ(h[i * 4 + j], h[j * 4 + i]);
  }
  EXPECT_GT(checked, 300);
}

}  // namespace
}  // namespace tubeguard::engine::expr
