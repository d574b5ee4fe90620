// Tests of api::parse_json_text (strict JSON text) and api::safe_excerpt (document content in
// messages): what nlohmann::json::parse lets through is refused, and no message ever carries a
// byte of the input.
#include "api/json_text.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tubeguard::api {
namespace {

using nlohmann::json;
using namespace std::string_literals;

ScenarioError ErrorOf(const std::string& text) {
  try {
    const json doc = parse_json_text(text);
    ADD_FAILURE() << "expected a ScenarioError, but the text parsed as " << doc.dump();
  } catch (const ScenarioError& e) {
    return e;
  }
  return ScenarioError("<none>", "<none>");
}

// A message that quotes no input byte: printable ASCII only (nlohmann's own vocabulary and
// numbers), so that it dumps as JSON and prints on a terminal as it is.
::testing::AssertionResult PrintableAscii(const std::string& s) {
  for (unsigned char c : s)
    if (c < 0x20 || c > 0x7E)
      return ::testing::AssertionFailure()
             << "byte 0x" << std::hex << int(c) << " in \"" << s << "\"";
  return ::testing::AssertionSuccess();
}

std::string Nested(int depth) { return std::string(depth, '[') + std::string(depth, ']'); }

// ---------------------------------------------------------------------------------------------
// Accepted text.

TEST(ParseJsonText, ReadsADocumentWithEveryKindOfValue) {
  const json doc = parse_json_text(
      R"( {"a": [1, -2, 18446744073709551615, 0.5, "s\u00e9", true, false, null], "b": {}} )");
  EXPECT_EQ(doc, json::parse(R"({"a": [1, -2, 18446744073709551615, 0.5, "sé", true, false,
                                      null], "b": {}})"));
  EXPECT_TRUE(doc["a"][2].is_number_unsigned());
  EXPECT_EQ(parse_json_text("3"), json(3)) << "expected a scalar root to be a document too";
}

TEST(ParseJsonText, SameKeyInDifferentObjectsIsNotADuplicate) {
  const json doc = parse_json_text(R"({"a": {"k": 1}, "b": {"k": 2}, "c": [{"k": 3}, {"k": 4}]})");
  EXPECT_EQ(doc["c"][1]["k"], 4);
}

TEST(ParseJsonText, NestingOf64LevelsIsAccepted) {
  EXPECT_NO_THROW(parse_json_text(Nested(kMaxJsonDepth)));
  EXPECT_EQ(kMaxJsonDepth, 64);
}

// ---------------------------------------------------------------------------------------------
// Refused text.

TEST(ParseJsonText, ByteOrderMarkIsRefused) {
  // nlohmann skips it silently.
  EXPECT_TRUE(json::parse("\xEF\xBB\xBF{}").is_object());
  const ScenarioError e = ErrorOf("\xEF\xBB\xBF{}");
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(e.message(),
            "invalid JSON at line 1, column 1 (byte 1): a byte order mark is not allowed");
}

TEST(ParseJsonText, NulByteAfterTheDocumentIsRefused) {
  // nlohmann reads a NUL as the end of the input, so what follows it would pass unread.
  const std::string text = "{}\0{\"hidden\": 1}"s;
  EXPECT_TRUE(json::parse(text).is_object());
  const ScenarioError e = ErrorOf(text);
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(e.message(), "invalid JSON at line 1, column 3 (byte 3): NUL byte");
}

TEST(ParseJsonText, NulByteInsideAStringIsRefused) {
  const ScenarioError e = ErrorOf("{\"name\": \"a\0b\"}"s);
  EXPECT_NE(e.message().find("(byte 12): NUL byte"), std::string::npos) << e.message();
}

TEST(ParseJsonText, ContentAfterTheDocumentIsRefused) {
  for (const std::string text : {"{} x", "{}{}", "[1] 2", "{\"a\": 1}\n}"}) {
    const ScenarioError e = ErrorOf(text);
    EXPECT_EQ(e.path(), "") << text;
    EXPECT_NE(e.message().find("expected end of input"), std::string::npos)
        << text << ": " << e.message();
  }
}

TEST(ParseJsonText, RepeatedKeyIsRefusedAtItsPath) {
  const ScenarioError e = ErrorOf(
      R"({"attacks": [{"start": 1, "profile": {"type": "bias", "value": 1, "value": 2}}]})");
  EXPECT_EQ(e.path(), "attacks[0].profile.value");
  EXPECT_EQ(e.message(), "duplicate key");
  EXPECT_EQ(std::string(e.what()), "attacks[0].profile.value: duplicate key");
}

TEST(ParseJsonText, RepeatedKeyAtTheRootIsNamedByItself) {
  EXPECT_EQ(ErrorOf(R"({"name": "a", "duration": 1, "name": "b"})").path(), "name");
}

TEST(ParseJsonText, RepeatedKeyUnderNestedArraysIsNamedByTheirIndices) {
  EXPECT_EQ(ErrorOf(R"([[{}], [1, {"a": 1}, {"b": {"c": 1, "c": 1}}]])").path(), "[1][2].b.c");
}

TEST(ParseJsonText, RepeatedLongKeyIsNamedCutShort) {
  const std::string key(200, 'k');
  const ScenarioError e = ErrorOf("{\"" + key + "\": 1, \"" + key + "\": 2}");
  EXPECT_EQ(e.path(), std::string(64, 'k') + "\u2026");
}

TEST(ParseJsonText, NestingDeeperThan64LevelsIsRefused) {
  const ScenarioError e = ErrorOf(Nested(kMaxJsonDepth + 1));
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(e.message(), "invalid JSON: nested deeper than 64 levels");
}

TEST(ParseJsonText, HostileNestingIsRefusedWithoutReadingItAll) {
  // A million unclosed brackets: refused at the 65th, long before any stack could overflow.
  const ScenarioError e = ErrorOf(std::string(1'000'000, '['));
  EXPECT_EQ(e.message(), "invalid JSON: nested deeper than 64 levels");
}

TEST(ParseJsonText, InvalidUtf8InAStringIsRefused) {
  for (const std::string bad :
       {"\xFF", "\xC0\xAF", "\xED\xA0\x80", "\xF4\x90\x80\x80", "\xE2\x82"}) {
    const ScenarioError e = ErrorOf("{\"name\": \"a" + bad + "b\"}");
    EXPECT_EQ(e.path(), "");
    EXPECT_NE(e.message().find("ill-formed UTF-8"), std::string::npos) << e.message();
  }
}

TEST(ParseJsonText, InvalidUtf8InAKeyIsRefused) {
  const ScenarioError e = ErrorOf("{\"na\xFFme\": 1}");
  EXPECT_NE(e.message().find("ill-formed UTF-8"), std::string::npos) << e.message();
}

TEST(ParseJsonText, LoneSurrogateEscapesAreRefused) {
  EXPECT_NE(ErrorOf(R"(["\ud800"])").message().find("surrogate"), std::string::npos);
  EXPECT_NE(ErrorOf(R"(["\udc00x"])").message().find("surrogate"), std::string::npos);
}

TEST(ParseJsonText, SyntaxErrorNamesLineColumnAndByte) {
  const ScenarioError e = ErrorOf("{\n  \"name\": x\n}");
  EXPECT_EQ(e.path(), "");
  EXPECT_EQ(e.message().rfind("invalid JSON at line 2, column 11 (byte 13): syntax error", 0), 0u)
      << e.message();
}

TEST(ParseJsonText, NumberTooLargeForADoubleIsOutOfRange) {
  const ScenarioError e = ErrorOf("[1, 1e400]");
  EXPECT_NE(e.message().find("number out of range"), std::string::npos) << e.message();
  EXPECT_EQ(e.message().find("1e400"), std::string::npos) << e.message();
}

TEST(ParseJsonText, MessagesQuoteNoByteOfTheInput) {
  const std::vector<std::string> hostile = {
      "{\"a\": tru\xFF\xFE}",           // invalid UTF-8 where a literal goes
      "{\"a\": \"\xC3\x28\"}",          // invalid UTF-8 in a string
      "\xFF",                           // nothing but a bad byte
      "{\"a\": 1,\n \"\xE2\x82\": 2}",  // a truncated sequence in a key
      "[\"\x1B[31m\"]",                 // a terminal escape in a string
      "{\"a\": 1e999}",                 // nlohmann quotes the number
      "[1, 2, \"abc",                   // cut short inside a string
      "{\"a\" 1}",                      // a missing colon
  };
  for (const std::string& text : hostile) {
    // The message that crashed the server: nlohmann's quotes the bytes it last read.
    EXPECT_THROW(json parsed = json::parse(text), json::exception)
        << "expected nlohmann to refuse it too";
    const ScenarioError e = ErrorOf(text);
    EXPECT_TRUE(PrintableAscii(e.message()));
    EXPECT_EQ(e.message().find("last read"), std::string::npos) << e.message();
    EXPECT_NO_THROW((void)json({{"message", e.message()}}).dump());
  }
}

TEST(ParseJsonText, SyntaxErrorsKeepWhatWasExpected) {
  const ScenarioError e = ErrorOf("{\"a\" 1}");
  EXPECT_NE(e.message().find("expected ':'"), std::string::npos) << e.message();
}

// ---------------------------------------------------------------------------------------------
// safe_excerpt

TEST(SafeExcerpt, KeepsShortValidTextAsItIs) {
  EXPECT_EQ(safe_excerpt("controller.horizon"), "controller.horizon");
  EXPECT_EQ(safe_excerpt("h\u00e9\u20ac\U0001F600"), "h\u00e9\u20ac\U0001F600");
  EXPECT_EQ(safe_excerpt(std::string(64, 'a')), std::string(64, 'a')) << "64 bytes fit";
}

TEST(SafeExcerpt, CutsLongTextAtACharacterBoundaryWithAnEllipsis) {
  EXPECT_EQ(safe_excerpt(std::string(65, 'a')), std::string(64, 'a') + "\u2026");
  std::string odd = "a";
  for (int i = 0; i < 40; ++i) odd += "\u00e9";
  std::string expected = "a";
  for (int i = 0; i < 31; ++i) expected += "\u00e9";
  EXPECT_EQ(safe_excerpt(odd), expected + "\u2026") << "a two-byte character is not split";
  EXPECT_EQ(safe_excerpt("abcdef", 3), "abc\u2026");
}

TEST(SafeExcerpt, ReplacesInvalidBytesAndControlCharacters) {
  const std::string r = "\uFFFD";
  EXPECT_EQ(safe_excerpt("a\xFF"
                         "b"),
            "a" + r + "b");
  EXPECT_EQ(safe_excerpt("\xC0\xAF"), r + r) << "an overlong form is two bad bytes";
  EXPECT_EQ(safe_excerpt("\xED\xA0\x80"), r + r + r) << "a surrogate is not a character";
  EXPECT_EQ(safe_excerpt("\xE2\x82"), r + r) << "a truncated sequence";
  EXPECT_EQ(safe_excerpt("\x1B[31m"), r + "[31m") << "a terminal escape";
  EXPECT_EQ(safe_excerpt("\xC2\x9B"
                         "2J"),
            r + "2J")
      << "the C1 control CSI";
  EXPECT_EQ(safe_excerpt("a\nb\x7F"), "a" + r + "b" + r);
}

TEST(SafeExcerpt, AnyInputGivesTextThatDumpsAsJson) {
  std::string all;
  for (int c = 0; c < 256; ++c) all += static_cast<char>(c);
  for (std::size_t max : {std::size_t{1}, std::size_t{64}, std::size_t{10'000}})
    EXPECT_NO_THROW((void)json(safe_excerpt(all, max)).dump()) << "max " << max;
}

TEST(JsonInteger, ReadsIntegersAndWholeDoublesWithinTheType) {
  EXPECT_EQ(json_integer<long>(json(-7)), -7);
  EXPECT_EQ(json_integer<long>(json(400.0)), 400);
  EXPECT_EQ(json_integer<long>(json::parse("9223372036854775807")), 9223372036854775807L);
  EXPECT_EQ(json_integer<std::uint64_t>(json::parse("18446744073709551615")), ~std::uint64_t{0});
  EXPECT_EQ(json_integer<int>(json(-2147483648.0)), -2147483647 - 1);
}

TEST(JsonInteger, RefusesWhatTheTypeCannotHold) {
  // 4009223372036854775807 does not fit 64 bits: nlohmann reads it as a double.
  EXPECT_THROW(json_integer<long>(json::parse("4009223372036854775807")), json::out_of_range);
  EXPECT_THROW(json_integer<long>(json::parse("9223372036854775808")), json::out_of_range);
  EXPECT_THROW(json_integer<long>(json(9223372036854775808.0)), json::out_of_range);
  EXPECT_THROW(json_integer<long>(json(1e300)), json::out_of_range);
  EXPECT_THROW(json_integer<std::uint64_t>(json(-1)), json::out_of_range);
  EXPECT_THROW(json_integer<std::uint64_t>(json(18446744073709551616.0)), json::out_of_range);
  EXPECT_THROW(json_integer<int>(json(2147483648L)), json::out_of_range);
  EXPECT_THROW(json_integer<long>(json(2.5)), json::type_error);
  EXPECT_THROW(json_integer<long>(json(std::nan(""))), json::type_error);
  EXPECT_THROW(json_integer<long>(json("3")), json::type_error);
  EXPECT_THROW(json_integer<long>(json(true)), json::type_error);
}

}  // namespace
}  // namespace tubeguard::api
