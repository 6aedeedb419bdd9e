#include "datasets/formats/pickle_machine.h"

#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "core/error.h"
#include "tests/formats/format_error_of.h"

namespace tb {
namespace {

using ::tb::testing::format_error_of;
using namespace std::string_literals;

// A policy of its own: one global test.point(x, y) that makes an object,
// BUILD setting its label from a str, persistent ids naming their length.
class PointPolicy : public PicklePolicy {
 public:
  PickleRules r;

  const PickleRules& rules() const override { return r; }
  PickleNode* global(PickleMachine& m, std::string_view module, std::string_view name) override {
    if (module == "test" && name == "point") return m.global_node("test.point", 1);
    m.fail("refused global '" + std::string(module) + "." + std::string(name) + "'");
  }
  PickleNode* call(PickleMachine& m, PickleNode* f, const std::vector<PickleNode*>& args, const char*) override {
    m.arity(f, args, 2, 2);
    PickleNode* p = m.object_node(7);
    p->i = args[0]->i * 10 + args[1]->i;
    return p;
  }
  void build(PickleMachine& m, PickleNode* target, PickleNode* state) override {
    if (target->type == PickleType::kObject && state->type == PickleType::kStr) {
      target->s = state->s;
      return;
    }
    PicklePolicy::build(m, target, state);
  }
  PickleNode* persistent_load(PickleMachine& m, PickleNode* pid) override {
    if (pid->type != PickleType::kStr) m.fail("a persistent id must be a str");
    return m.make_int(static_cast<std::int64_t>(pid->s.size()));
  }
  std::string object_name(const PickleNode&) const override { return "a point"; }
};

// The plain values only: no globals, the default refusals.
class PlainPolicy : public PicklePolicy {
 public:
  PickleNode* global(PickleMachine& m, std::string_view, std::string_view) override { m.fail("no globals"); }
  PickleNode* call(PickleMachine& m, PickleNode*, const std::vector<PickleNode*>&, const char*) override {
    m.fail("no calls");
  }
  std::string object_name(const PickleNode&) const override { return "an object"; }
};

std::string machine_str(const std::string& s) { return "X" + std::string(1, static_cast<char>(s.size())) + "\0\0\0"s + s; }

// The message reading `bytes` as x.pkl with `policy` gives.
std::string refusal(const std::string& bytes, PicklePolicy& policy, const std::string& place = "") {
  const std::string file = "x.pkl";
  return format_error_of([&] {
    PickleMachine m(bytes, file, place, policy);
    m.run();
  });
}
std::string refusal(const std::string& bytes) {
  PlainPolicy plain;
  return refusal(bytes, plain);
}

TEST(PickleMachine, HeaderExample) {
  PlainPolicy plain;
  const std::string file = "x.pkl";
  PickleMachine m("\x80\x02]K\x07" "a.", file, "", plain);
  const PickleNode* v = m.run();
  ASSERT_EQ(v->type, PickleType::kList);
  ASSERT_EQ(v->items.size(), 1u);
  EXPECT_EQ(v->items[0]->i, 7);
  EXPECT_EQ(m.protocol(), 2);
}

TEST(PickleMachine, PlainValuesAsPythonBuildsThem) {
  PlainPolicy plain;
  const std::string file = "x.pkl";
  // {"a": 1, "b": 2, "a": 3}: "a" keeps its place and takes 3; True and 1 are one key.
  const std::string bytes = "\x80\x02}q\x00("s + machine_str("a") + "K\x01" + machine_str("b") + "K\x02" + machine_str("a") + "K\x03" +
                            "\x88K\x04K\x01K\x05u.";
  PickleMachine m(bytes, file, "", plain);
  const PickleNode* d = m.run();
  ASSERT_EQ(d->type, PickleType::kDict);
  ASSERT_EQ(d->items.size(), 6u);
  EXPECT_EQ(d->items[0]->s, "a");
  EXPECT_EQ(d->items[1]->i, 3);
  EXPECT_EQ(d->items[2]->s, "b");
  EXPECT_EQ(d->items[4]->type, PickleType::kBool);
  EXPECT_EQ(d->items[5]->i, 5);
  // Memoised values are shared, not copied; INT "01" is True; LONG1 is two's complement.
  const std::string memo = "K\x07q\x00h\x00h\x00\x87I01\n\x8a\x02\x00\xff\x87."s;
  PickleMachine mm(memo, file, "", plain);
  const PickleNode* t = mm.run();
  ASSERT_EQ(t->items.size(), 3u);
  const PickleNode* three = t->items[0];
  EXPECT_EQ(three->items[0], three->items[2]);
  EXPECT_EQ(three->items[1]->i, 7);
  EXPECT_EQ(t->items[1]->type, PickleType::kBool);
  EXPECT_TRUE(t->items[1]->b);
  EXPECT_EQ(t->items[2]->i, -256);
  EXPECT_EQ(mm.protocol(), 0);
}

TEST(PickleMachine, GlobalsCallsBuildAndPersistentIdsGoToThePolicy) {
  PointPolicy points;
  const std::string file = "p.pkl";
  const std::string bytes = "\x80\x02" "ctest\npoint\nK\x01K\x02\x86R" + machine_str("abc") + "b" + machine_str("id") + "QPxyz\n\x87.";
  PickleMachine m(bytes, file, "", points);
  const PickleNode* t = m.run();
  ASSERT_EQ(t->items.size(), 3u);
  EXPECT_EQ(t->items[0]->type, PickleType::kObject);
  EXPECT_EQ(t->items[0]->tag, 7);
  EXPECT_EQ(t->items[0]->i, 12);
  EXPECT_EQ(t->items[0]->s, "abc");
  EXPECT_EQ(t->items[1]->i, 2);  // BINPERSID "id"
  EXPECT_EQ(t->items[2]->i, 3);  // PERSID "xyz"
  EXPECT_EQ(m.a_type(t->items[0]), "a point");
  EXPECT_EQ(refusal("ctest\nother\n.", points), "x.pkl: byte 0: refused global 'test.other'");
  EXPECT_EQ(refusal("ctest\npoint\n)R.", points), "x.pkl: byte 13: test.point() called with 0 arguments, expected 2");
}

TEST(PickleMachine, CallsAreCheckedBeforeThePolicySeesThem) {
  PointPolicy points;
  EXPECT_EQ(refusal("K\x01)R."), "x.pkl: byte 3: REDUCE of an int, which is not callable");
  EXPECT_EQ(refusal("ctest\npoint\nK\x01R.", points),
            "x.pkl: byte 14: REDUCE of test.point: the arguments are an int, not a tuple");
  // OBJ: the class and its arguments above a MARK.
  const std::string file = "x.pkl";
  const std::string obj = "(ctest\npoint\nK\x01K\x02o" + machine_str("x") + "b.";
  PickleMachine m(obj, file, "", points);
  const PickleNode* p = m.run();
  EXPECT_EQ(p->i, 12);
  EXPECT_EQ(p->s, "x");
  EXPECT_EQ(refusal("(o."), "x.pkl: byte 1: OBJ without a class");
}

TEST(PickleMachine, DefaultRefusalsOfAPolicy) {
  EXPECT_EQ(refusal("]N\x81."), "x.pkl: byte 2: NEWOBJ of a list is not supported");
  EXPECT_EQ(refusal("]N}\x92."), "x.pkl: byte 3: NEWOBJ_EX of a list is not supported");
  EXPECT_EQ(refusal("]Nb."), "x.pkl: byte 2: BUILD on a list is not supported");
  EXPECT_EQ(refusal("NQ."), "x.pkl: byte 1: persistent ids (PERSID) are not supported");
  EXPECT_EQ(refusal("\x82\x01."), "x.pkl: byte 0: extension codes (EXT1/EXT2/EXT4) are not supported");
  EXPECT_EQ(refusal("\xff."), "x.pkl: byte 0: unknown opcode 0xff");
}

TEST(PickleMachine, TheRulesLimitOpcodesProtocolMarksAndValues) {
  PointPolicy p;
  p.r.opcodes = std::string_view("\x80NK\x85", 4);
  EXPECT_EQ(refusal("\x80\x02K\x01\x85.", p), "(no FormatError)");
  EXPECT_EQ(refusal("\x80\x02G\x00\x00\x00\x00\x00\x00\x00\x00."s, p), "x.pkl: byte 2: opcode 0x47 is not read here");
  p.r = PickleRules{};
  p.r.max_protocol = 2;
  EXPECT_EQ(refusal("\x80\x03N.", p), "x.pkl: byte 0: unsupported pickle protocol 3 (expected 0 to 2)");
  p.r.max_values = 3;
  p.r.values_note = " (a note)";
  EXPECT_EQ(refusal("NNN\x87.", p), "x.pkl: byte 3: the pickle makes more than 3 values (a note)");
  EXPECT_EQ(refusal("NN\x86.", p), "(no FormatError)");
  p.r.max_marks = 2;
  EXPECT_EQ(refusal("(((", p), "x.pkl: byte 2: nesting deeper than 2 marks");
}

TEST(PickleMachine, InputThatEndsEarlyInTheRulesWord) {
  PointPolicy p;
  EXPECT_EQ(refusal("N", p), "x.pkl: byte 1: truncated: no STOP opcode");
  p.r.truncated = "cut short";
  EXPECT_EQ(refusal("\x80", p), "x.pkl: byte 0: cut short: opcode 0x80 needs 1 more bytes, 0 left");
  EXPECT_EQ(refusal("X\x05\x00\x00\x00" "ab"s, p), "x.pkl: byte 0: cut short: a length of 5 bytes with 2 left");
  EXPECT_EQ(refusal("ctest\npoi", p), "x.pkl: byte 0: cut short: a text argument without its newline");
}

TEST(PickleMachine, Python2StringsAreLatin1OrUtf8AsTheRulesSay) {
  PointPolicy p;
  const std::string file = "x.pkl";
  const std::string e_acute = "U\x01\xe9.";
  PickleMachine m(e_acute, file, "", p);
  EXPECT_EQ(m.run()->s, "\xc3\xa9");
  p.r.py2_strings_latin1 = false;
  EXPECT_EQ(refusal(e_acute, p), "x.pkl: byte 0: invalid UTF-8 at byte 0 of a str");
  const std::string utf8 = "U\x02\xc3\xa9.";
  PickleMachine m8(utf8, file, "", p);
  EXPECT_EQ(m8.run()->s, "\xc3\xa9");
}

TEST(PickleMachine, MessagesNameThePlaceAndTheByte) {
  PlainPolicy plain;
  EXPECT_EQ(refusal("K\x01h\x05.", plain, "entry a/data.pkl "),
            "x.pkl: entry a/data.pkl byte 2: memo key 5 was never stored");
  const std::string file = "x.pkl";
  const std::string bytes = "]K\x01" "a.";
  EXPECT_EQ(format_error_of([&] {
              PickleMachine m(bytes, file, "entry a/data.pkl ", plain);
              m.run();
              m.fail_end("the value is wrong");
            }),
            "x.pkl: entry a/data.pkl byte 5: the value is wrong");
}

// STOP takes the top value above the latest MARK, as Python's unpickler does.
TEST(PickleMachine, StopTakesTheValueAboveTheLatestMark) {
  PlainPolicy plain;
  const std::string file = "x.pkl";
  EXPECT_EQ(refusal("K\x01(."), "x.pkl: byte 3: stack underflow (an opcode needs a value the stack does not hold)");
  EXPECT_EQ(refusal("."), "x.pkl: byte 0: STOP with an empty stack");
  const std::string bytes = "K\x01(K\x02.";
  PickleMachine m(bytes, file, "", plain);
  EXPECT_EQ(m.run()->i, 2);
}

TEST(PickleMachine, MalformedValuesAreNamedWithTheirType) {
  EXPECT_EQ(refusal("a."), "x.pkl: byte 0: stack underflow (an opcode needs a value the stack does not hold)");
  EXPECT_EQ(refusal("K\x01NaN."), "x.pkl: byte 3: APPEND to an int, not a list");
  EXPECT_EQ(refusal("N(e."), "x.pkl: byte 2: APPENDS to None, not a list");
  EXPECT_EQ(refusal("](\x90."), "x.pkl: byte 2: ADDITEMS to a list, not a set");
  EXPECT_EQ(refusal("]NNs."), "x.pkl: byte 3: SETITEM on a list, not a dict");
  EXPECT_EQ(refusal("}]Ns."), "x.pkl: byte 3: a list is not hashable as a dict key");
  EXPECT_EQ(refusal("}(Nu."), "x.pkl: byte 3: SETITEMS with an odd number of items");
  EXPECT_EQ(refusal("(Nd."), "x.pkl: byte 2: DICT with an odd number of items");
  EXPECT_EQ(refusal("\x8a\x09\x00\x00\x00\x00\x00\x00\x00\x00\x01."s), "x.pkl: byte 0: an integer wider than 64 bits");
  EXPECT_EQ(refusal("X\x02\x00\x00\x00\xc3\x28."s), "x.pkl: byte 0: invalid UTF-8 at byte 0 of a str");
  EXPECT_EQ(refusal("NN\x93."), "x.pkl: byte 2: STACK_GLOBAL needs two str");
}

}  // namespace
}  // namespace tb
