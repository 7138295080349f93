// Tests of the option declarations (config/schema.h) and the YAML helpers under them: decoding
// every option type, the messages and locations of bad values, canonical text, docs metadata.
#include "config/schema.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "config/yaml_util.h"
#include "pipeline/core/errors.h"

namespace s2m {
namespace {

enum class Mode { kFast, kAccurate };

// One field of every kind a stage can declare.
struct Opts {
  int iterations = 30;
  int offset = 0;
  double ratio = 0.25;
  bool enabled = true;
  Length radius = Length::Auto(2.0);
  Length step = Length::Absolute(0.01);
  Mode mode = Mode::kFast;
  Eigen::Vector3d up{0.0, 0.0, 1.0};
  std::string label = "scan";
};

const Schema<Opts>& opts_schema() {
  static const Schema<Opts> schema = [] {
    Schema<Opts> s("test", "a stage for tests");
    s.option("iterations", &Opts::iterations, "", Range::Closed(1, 100), "iteration cap")
        .option("offset", &Opts::offset, "", Range::Any(), "any integer")
        .option("ratio", &Opts::ratio, "", Range::Closed(0, 1), "a share")
        .option("enabled", &Opts::enabled, "switch")
        .option("radius", &Opts::radius, Range::Positive(), "search radius")
        .option("step", &Opts::step, Range::Positive(), "step length")
        .choice("mode", &Opts::mode, {{"fast", Mode::kFast}, {"accurate", Mode::kAccurate}},
                "speed or accuracy")
        .option("up", &Opts::up, "", "up direction")
        .option("label", &Opts::label, "a name");
    return s;
  }();
  return schema;
}

Opts decode(const std::string& yaml, IssueList* issues) {
  return opts_schema().decode(YAML::Load(yaml), "stages.test", issues);
}

// The single issue a section produces, formatted.
std::string only_issue(const std::string& yaml) {
  IssueList issues("p.yaml");
  decode(yaml, &issues);
  if (issues.issues().size() != 1) return "expected 1 issue, got " + std::to_string(issues.issues().size());
  return issues.issues()[0].format();
}

TEST(Schema, DeclarationsCarryDefaultsUnitsAndRanges) {
  const auto d = opts_schema().declarations();
  ASSERT_EQ(d.size(), 9u);
  EXPECT_EQ(d[0].name, "iterations");
  EXPECT_EQ(d[0].type, "integer");
  EXPECT_EQ(d[0].default_text, "30");
  EXPECT_EQ(d[0].range, "[1, 100]");
  EXPECT_EQ(d[1].range, "");
  EXPECT_EQ(d[2].default_text, "0.25");
  EXPECT_EQ(d[3].type, "bool");
  EXPECT_EQ(d[3].default_text, "true");
  EXPECT_EQ(d[4].type, "length");
  EXPECT_EQ(d[4].default_text, "auto*2");
  EXPECT_EQ(d[4].unit, "scan units | auto");
  EXPECT_EQ(d[4].range, "> 0");
  EXPECT_EQ(d[5].default_text, "0.01");
  EXPECT_EQ(d[6].type, "choice");
  EXPECT_EQ(d[6].default_text, "fast");
  EXPECT_EQ(d[6].range, "fast | accurate");
  EXPECT_EQ(d[7].default_text, "[0, 0, 1]");
  EXPECT_EQ(d[8].default_text, "scan");
  EXPECT_EQ(opts_schema().section(), "test");
}

TEST(Schema, DecodesEveryType) {
  IssueList issues("p.yaml");
  const Opts o = decode(
      "iterations: 7\noffset: -4\nratio: 0.5\nenabled: off\nradius: auto*3\nstep: 0.5\nmode: accurate\n"
      "up: [1, -2, 3.5]\nlabel: front",
      &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.iterations, 7);
  EXPECT_EQ(o.offset, -4);
  EXPECT_EQ(o.ratio, 0.5);
  EXPECT_FALSE(o.enabled);
  EXPECT_EQ(o.radius, Length::Auto(3.0));
  EXPECT_DOUBLE_EQ(o.radius.resolve(0.002), 0.006);
  EXPECT_EQ(o.step, Length::Absolute(0.5));
  EXPECT_DOUBLE_EQ(o.step.resolve(0.002), 0.5);
  EXPECT_EQ(o.mode, Mode::kAccurate);
  EXPECT_EQ(o.up, Eigen::Vector3d(1, -2, 3.5));
  EXPECT_EQ(o.label, "front");
}

TEST(Schema, NullOrAbsentSectionGivesDefaults) {
  IssueList issues("p.yaml");
  const Opts o = opts_schema().decode(YAML::Node(), "stages.test", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.iterations, 30);
  EXPECT_EQ(o.radius, Length::Auto(2.0));
  EXPECT_EQ(opts_schema().decode(YAML::Load("{}"), "stages.test", &issues).iterations, 30);
  EXPECT_TRUE(issues.empty());
}

TEST(Schema, LengthForms) {
  IssueList issues("p.yaml");
  // `auto` takes the option's default multiple; an option whose default is absolute uses 1.
  Opts o = decode("radius: auto\nstep: auto", &issues);
  EXPECT_EQ(o.radius, Length::Auto(2.0));
  EXPECT_EQ(o.step, Length::Auto(1.0));
  o = decode("radius: auto*2\nstep: auto*0.25", &issues);
  EXPECT_EQ(o.radius, Length::Auto(2.0));
  EXPECT_EQ(o.step, Length::Auto(0.25));
  o = decode("radius: 0.5\nstep: 2e-3", &issues);
  EXPECT_EQ(o.radius, Length::Absolute(0.5));
  EXPECT_EQ(o.step, Length::Absolute(0.002));
  EXPECT_TRUE(issues.empty());

  Length l;
  std::string error;
  EXPECT_FALSE(parse_length("auto*", 1.0, &l, &error));
  EXPECT_FALSE(parse_length("auto*x", 1.0, &l, &error));
  EXPECT_FALSE(parse_length("autox", 1.0, &l, &error));
  EXPECT_FALSE(parse_length("1mm", 1.0, &l, &error));
  EXPECT_EQ(Length::Auto(1.0).text(), "auto");
  EXPECT_EQ(Length::Auto(1.5).text(), "auto*1.5");
  EXPECT_EQ(Length::Absolute(0.002).text(), "0.002");
}

TEST(Schema, WrongTypesAreLocatedIssues) {
  EXPECT_EQ(only_issue("iterations: 2.5"),
            "p.yaml:1:13: stages.test.iterations: expected an integer, got '2.5'");
  EXPECT_EQ(only_issue("ratio: [1]"), "p.yaml:1:8: stages.test.ratio: expected a number, got a list");
  EXPECT_EQ(only_issue("enabled: maybe"),
            "p.yaml:1:10: stages.test.enabled: expected true or false, got 'maybe'");
  EXPECT_EQ(only_issue("radius: big"),
            "p.yaml:1:9: stages.test.radius: expected a length (a number, 'auto' or 'auto*K'), got 'big'");
  EXPECT_EQ(only_issue("up: [1, 2]"), "p.yaml:1:5: stages.test.up: expected a list of 3 numbers, got a list");
  EXPECT_EQ(only_issue("up: [1, x, 2]"),
            "p.yaml:1:5: stages.test.up: expected a list of 3 numbers, got a list");
  EXPECT_EQ(only_issue("label: {a: 1}"), "p.yaml:1:8: stages.test.label: expected a string, got a mapping");
  // Beyond int: not silently wrapped around.
  EXPECT_EQ(only_issue("offset: 99999999999"),
            "p.yaml:1:9: stages.test.offset: expected an integer, got '99999999999'");
  EXPECT_EQ(only_issue("- 1\n- 2"), "p.yaml:1:1: stages.test: expected a mapping of options, got a list");
}

TEST(Schema, OutOfRangeValuesNameTheRange) {
  EXPECT_EQ(only_issue("iterations: 0"), "p.yaml:1:13: stages.test.iterations: must be [1, 100], got 0");
  EXPECT_EQ(only_issue("ratio: 1.5"), "p.yaml:1:8: stages.test.ratio: must be [0, 1], got 1.5");
  EXPECT_EQ(only_issue("radius: -0.1"), "p.yaml:1:9: stages.test.radius: must be > 0, got -0.1");
  EXPECT_EQ(only_issue("radius: 0"), "p.yaml:1:9: stages.test.radius: must be > 0, got 0");
  EXPECT_EQ(only_issue("step: auto*0"), "p.yaml:1:7: stages.test.step: must be > 0, got auto*0");
}

TEST(Schema, RangeProblemChecksOptionsBuiltInCode) {
  Opts o;
  EXPECT_EQ(opts_schema().range_problem(o), "");  // the defaults are in range
  o.iterations = 0;
  EXPECT_EQ(opts_schema().range_problem(o), "iterations: must be [1, 100], got 0");
  o.iterations = 5;
  o.ratio = std::nan("");
  EXPECT_EQ(opts_schema().range_problem(o), "ratio: must be [0, 1], got nan");
  o.ratio = 0.5;
  o.radius = Length::Auto(0);
  EXPECT_EQ(opts_schema().range_problem(o), "radius: must be > 0, got auto*0");
  o.radius = Length::Absolute(2);
  o.step = Length::Absolute(std::numeric_limits<double>::infinity());
  EXPECT_EQ(opts_schema().range_problem(o), "step: must be > 0, got inf");
  o.step = Length::Absolute(1);
  o.offset = -7;  // Range::Any
  EXPECT_EQ(opts_schema().range_problem(o), "");
  // The first option out of range, in declaration order.
  o.iterations = 200;
  o.ratio = 2;
  EXPECT_EQ(opts_schema().range_problem(o), "iterations: must be [1, 100], got 200");
}

TEST(Schema, UnknownOptionSuggestsNearestName) {
  EXPECT_EQ(only_issue("enabled: true\niteratoins: 3"),
            "p.yaml:2:1: unknown option 'iteratoins' in stages.test (did you mean 'iterations'?)");
  // Nothing close: no suggestion rather than a silly one.
  EXPECT_EQ(only_issue("colour: red"), "p.yaml:1:1: unknown option 'colour' in stages.test");
  EXPECT_EQ(only_issue("mode: acurate"),
            "p.yaml:1:7: stages.test.mode: expected one of fast | accurate, got 'acurate' (did you mean "
            "'accurate'?)");
}

TEST(Schema, RepeatedOptionIsAnIssue) {
  IssueList issues("p.yaml");
  const Opts o = decode("iterations: 5\nratio: 0.5\niterations: 9", &issues);
  ASSERT_EQ(issues.issues().size(), 1u);
  EXPECT_EQ(issues.issues()[0].format(),
            "p.yaml:3:1: duplicate option 'iterations' in stages.test (also at line 1)");
  EXPECT_EQ(o.iterations, 5);
}

TEST(Schema, AllIssuesOfASectionAreCollected) {
  IssueList issues("p.yaml");
  decode("iterations: -1\nradius: -2\nmodee: fast\nup: 3", &issues);
  ASSERT_EQ(issues.issues().size(), 4u);
  EXPECT_EQ(issues.issues()[0].line, 1);
  EXPECT_EQ(issues.issues()[1].line, 2);
  EXPECT_EQ(issues.issues()[2].line, 3);
  EXPECT_EQ(issues.issues()[3].line, 4);
  EXPECT_NE(issues.issues()[2].message.find("did you mean 'mode'?"), std::string::npos);
}

TEST(Schema, DecodeOrThrowThrowsConfigErrorWithEveryIssue) {
  try {
    opts_schema().decode_or_throw(YAML::Load("iterations: 0\nratio: 2"), "/x/p.yaml");
    FAIL() << "no ConfigError";
  } catch (const ConfigError& e) {
    ASSERT_EQ(e.issues().size(), 2u);
    EXPECT_EQ(e.issues()[0].format(), "/x/p.yaml:1:13: stages.test.iterations: must be [1, 100], got 0");
    EXPECT_EQ(std::string(e.what()), e.issues()[0].format() + " (and 1 more)");
  }
}

TEST(Schema, CanonicalTextIgnoresCommentsOrderAndSpelledDefaults) {
  const auto& s = opts_schema();
  const std::string a = s.canonical(YAML::Load("ratio: 0.5\nmode: accurate\n"));
  const std::string b =
      s.canonical(YAML::Load("# a comment\nmode: accurate   # why\niterations: 30\nradius: auto\n"
                             "ratio: 5e-1\nup: [0, 0, 1.0]\nenabled: yes\n"));
  EXPECT_EQ(a, b);
  EXPECT_NE(a, s.canonical(YAML::Load("ratio: 0.5\nmode: accurate\niterations: 31\n")));
  EXPECT_NE(a, s.canonical(YAML::Load("ratio: 0.5\nmode: accurate\nradius: auto*2.5\n")));
  // `auto*2` is what `auto` means for radius; the absolute 2 is not.
  EXPECT_EQ(s.canonical(YAML::Node()), s.canonical(YAML::Load("radius: auto*2")));
  EXPECT_NE(s.canonical(YAML::Node()), s.canonical(YAML::Load("radius: 2")));
  EXPECT_EQ(
      s.canonical(YAML::Node()),
      "enabled=true\niterations=30\nlabel=scan\nmode=fast\noffset=0\nradius=auto*2\nratio=0.25\nstep=0.01\n"
      "up=[0, 0, 1]\n");
}

TEST(Range, TextAndContains) {
  EXPECT_EQ(Range::Any().text(), "");
  EXPECT_EQ(Range::AtLeast(3).text(), ">= 3");
  EXPECT_EQ(Range::Positive().text(), "> 0");
  EXPECT_EQ(Range::Closed(0, 1).text(), "[0, 1]");
  EXPECT_EQ(Range::OpenClosed(0, 180).text(), "(0, 180]");
  EXPECT_TRUE(Range::Positive().contains(1e-300));
  EXPECT_FALSE(Range::Positive().contains(0.0));
  EXPECT_TRUE(Range::OpenClosed(0, 180).contains(180));
  EXPECT_FALSE(Range::OpenClosed(0, 180).contains(180.0000001));
  EXPECT_TRUE(Range::AtLeast(3).contains(3));
  EXPECT_FALSE(Range::AtLeast(3).contains(2.999));
}

TEST(YamlUtil, StrictScalarParsing) {
  long long i = 0;
  EXPECT_TRUE(parse_int("-12", &i));
  EXPECT_EQ(i, -12);
  EXPECT_FALSE(parse_int("12x", &i));
  EXPECT_FALSE(parse_int("1.0", &i));
  EXPECT_FALSE(parse_int("", &i));
  EXPECT_FALSE(parse_int("99999999999999999999", &i));
  double d = 0;
  EXPECT_TRUE(parse_double("1e-3", &d));
  EXPECT_EQ(d, 1e-3);
  EXPECT_FALSE(parse_double("0.5m", &d));
  EXPECT_FALSE(parse_double("nan", &d));
  EXPECT_FALSE(parse_double("inf", &d));
  bool b = false;
  EXPECT_TRUE(parse_bool("Yes", &b));
  EXPECT_TRUE(b);
  EXPECT_TRUE(parse_bool("off", &b));
  EXPECT_FALSE(b);
  EXPECT_FALSE(parse_bool("1", &b));
}

// A list of choices (e.g. export formats): order kept, single name accepted, names checked.
enum class Format { kPly, kObj, kStl };
struct ListOpts {
  std::vector<Format> formats{Format::kPly};
};

const Schema<ListOpts>& list_schema() {
  static const Schema<ListOpts> schema = [] {
    Schema<ListOpts> s("list", "a stage with a list of choices");
    s.choice_list("formats", &ListOpts::formats,
                  {{"ply", Format::kPly}, {"obj", Format::kObj}, {"stl", Format::kStl}}, "files to write");
    return s;
  }();
  return schema;
}

TEST(Schema, ChoiceListDecodesInOrderAndReportsBadNames) {
  const auto d = list_schema().declarations();
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].type, "choice list");
  EXPECT_EQ(d[0].default_text, "[ply]");
  EXPECT_EQ(d[0].range, "ply | obj | stl");

  IssueList issues("p.yaml");
  ListOpts o = list_schema().decode(YAML::Load("formats: [stl, ply]"), "stages.list", &issues);
  EXPECT_TRUE(issues.empty());
  EXPECT_EQ(o.formats, (std::vector<Format>{Format::kStl, Format::kPly}));
  EXPECT_EQ(list_schema().canonical_text(o), "formats=[stl, ply]\n");
  o = list_schema().decode(YAML::Load("formats: obj"), "stages.list", &issues);
  EXPECT_EQ(o.formats, (std::vector<Format>{Format::kObj}));
  o = list_schema().decode(YAML::Load("formats: []"), "stages.list", &issues);
  EXPECT_TRUE(o.formats.empty());
  EXPECT_TRUE(issues.empty());

  const auto one_issue = [](const std::string& yaml) {
    IssueList is("p.yaml");
    const ListOpts bad = list_schema().decode(YAML::Load(yaml), "stages.list", &is);
    EXPECT_EQ(bad.formats, (std::vector<Format>{Format::kPly})) << "a bad list leaves the default";
    return is.issues().size() == 1 ? is.issues()[0].format()
                                   : "issues: " + std::to_string(is.issues().size());
  };
  EXPECT_EQ(
      one_issue("formats: [ply, objj]"),
      "p.yaml:1:16: stages.list.formats: expected one of ply | obj | stl, got 'objj' (did you mean 'obj'?)");
  EXPECT_EQ(one_issue("formats: [obj, obj]"), "p.yaml:1:16: stages.list.formats: 'obj' is listed twice");
  EXPECT_EQ(one_issue("formats: {a: 1}"),
            "p.yaml:1:10: stages.list.formats: expected a list of ply | obj | stl, got a mapping");
}

TEST(YamlUtil, NearestNameAndFormatNumber) {
  const std::vector<std::string> names = {"voxel_size", "normal_radius", "outlier_ratio"};
  EXPECT_EQ(nearest_name("voxel_sise", names), "voxel_size");
  EXPECT_EQ(nearest_name("normalradius", names), "normal_radius");
  EXPECT_EQ(nearest_name("threads", names), "");
  EXPECT_EQ(did_you_mean("outlier_rati", names), " (did you mean 'outlier_ratio'?)");
  EXPECT_EQ(format_number(0.1), "0.1");
  EXPECT_EQ(format_number(30), "30");
  EXPECT_EQ(format_number(1e-6), "1e-06");
  EXPECT_EQ(format_number(1.0 / 3.0), "0.3333333333333333");
  EXPECT_EQ(std::stod(format_number(0.1 + 0.2)), 0.1 + 0.2);
}

TEST(YamlUtil, IssueAtNodeWithoutMarkIsUnlocated) {
  IssueList issues("p.yaml");
  YAML::Node built;
  built["a"] = 1;  // built in code: no mark
  issues.add(built["a"], "m");
  const YAML::Node& as_const = built;
  issues.add(as_const["missing"], "n");  // an invalid node must not throw
  ASSERT_EQ(issues.issues().size(), 2u);
  EXPECT_EQ(issues.issues()[0].format(), "p.yaml: m");
  EXPECT_EQ(issues.issues()[1].format(), "p.yaml: n");
  EXPECT_THROW(issues.throw_if_any(), ConfigError);
}

}  // namespace
}  // namespace s2m
