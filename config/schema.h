// Option declarations: each stage declares every option once (name, type, default, unit, range,
// one-line doc) in a Schema bound to the fields of its Options struct. That one declaration
// decodes YAML, validates it with FILE:LINE:COL messages, feeds docs/config.md, the `init`
// template and the config digest that decides staleness.
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "config/vocabulary.h"
#include "config/yaml_util.h"

namespace s2m {

// Decodes an AxisBox node; on a bad value appends an issue naming `path` (and the axis or key
// at fault) at the offending node, and returns false.
bool decode_axis_box(const YAML::Node& node, const std::string& path, AxisBox* out, IssueList* issues);

// Allowed interval of a number (for a Length: of its absolute value or multiple).
struct Range {
  double min = -std::numeric_limits<double>::infinity();
  double max = std::numeric_limits<double>::infinity();
  bool min_open = false;
  bool max_open = false;

  static Range Any() { return {}; }
  static Range AtLeast(double v) { return {v, std::numeric_limits<double>::infinity(), false, false}; }
  static Range Positive() { return {0.0, std::numeric_limits<double>::infinity(), true, false}; }
  static Range Closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Range OpenClosed(double lo, double hi) { return {lo, hi, true, false}; }
  bool contains(double v) const;
  std::string text() const;  // "> 0", "[0, 1]", "" for any
};

// "auto", "auto*K" or a number. Returns false with a reason on anything else.
bool parse_length(const std::string& text, double default_multiple, Length* out, std::string* error);

// How a node reads in an error message: 'text' for scalars, "a list", "a mapping", "nothing".
std::string describe(const YAML::Node& node);

// What the docs, `init` and `validate` know of one option.
struct OptionDecl {
  std::string name;
  std::string type;     // bool, integer, number, length, string, choice, vector3
  std::string default_text;
  std::string unit;     // "" for dimensionless
  std::string range;    // Range::text() or "a | b | c" for choices
  std::string doc;      // one line
};

// The type-erased face of a Schema, so the engine can hold every stage's schema in one list.
class SectionSchema {
 public:
  virtual ~SectionSchema() = default;
  virtual const std::string& section() const = 0;  // e.g. "preprocess"
  virtual const std::string& doc() const = 0;
  virtual std::vector<OptionDecl> declarations() const = 0;
  // Checks a section node (may be null: all defaults), appending issues; `path` names it in
  // messages, e.g. "stages.preprocess".
  virtual void validate(const YAML::Node& node, const std::string& path, IssueList* issues) const = 0;
  // Decoded values as sorted "name=value" lines: equal for configs that mean the same, whatever
  // comments, order or spelled-out defaults. Assumes validate passed.
  virtual std::string canonical(const YAML::Node& node) const = 0;
};

template <class T>
class Schema : public SectionSchema {
 public:
  Schema(std::string section, std::string doc) : section_(std::move(section)), doc_(std::move(doc)) {}

  Schema& option(const char* name, int T::*m, const char* unit, Range range, const char* doc) {
    return add(name, "integer", unit, range.text(), doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 long long v = 0;
                 if (!n.IsScalar() || !parse_int(n.Scalar(), &v) || v < std::numeric_limits<int>::min() ||
                     v > std::numeric_limits<int>::max()) {
                   is->add(n, p + ": expected an integer, got " + describe(n));
                 } else if (!range.contains(static_cast<double>(v))) {
                   is->add(n, p + ": must be " + range.text() + ", got " + n.Scalar());
                 } else {
                   t.*m = static_cast<int>(v);
                 }
               },
               [=](const T& t) { return std::to_string(t.*m); },
               [=](const T& t) {
                 return range.contains(static_cast<double>(t.*m))
                            ? std::string()
                            : std::string(name) + ": must be " + range.text() + ", got " + std::to_string(t.*m);
               });
  }

  Schema& option(const char* name, double T::*m, const char* unit, Range range, const char* doc) {
    return add(name, "number", unit, range.text(), doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 double v = 0;
                 if (!n.IsScalar() || !parse_double(n.Scalar(), &v)) {
                   is->add(n, p + ": expected a number, got " + describe(n));
                 } else if (!range.contains(v)) {
                   is->add(n, p + ": must be " + range.text() + ", got " + n.Scalar());
                 } else {
                   t.*m = v;
                 }
               },
               [=](const T& t) { return format_number(t.*m); },
               [=](const T& t) {
                 return std::isfinite(t.*m) && range.contains(t.*m)
                            ? std::string()
                            : std::string(name) + ": must be " + (range.text().empty() ? "finite" : range.text()) +
                                  ", got " + format_number(t.*m);
               });
  }

  Schema& option(const char* name, bool T::*m, const char* doc) {
    return add(name, "bool", "", "true | false", doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 bool v = false;
                 if (!n.IsScalar() || !parse_bool(n.Scalar(), &v)) {
                   is->add(n, p + ": expected true or false, got " + describe(n));
                 } else {
                   t.*m = v;
                 }
               },
               [=](const T& t) { return std::string(t.*m ? "true" : "false"); });
  }

  Schema& option(const char* name, std::string T::*m, const char* doc) {
    return add(name, "string", "", "", doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 if (!n.IsScalar()) {
                   is->add(n, p + ": expected a string, got " + describe(n));
                 } else {
                   t.*m = n.Scalar();
                 }
               },
               [=](const T& t) { return t.*m; });
  }

  // `range` applies to the absolute length and to the auto multiple alike.
  Schema& option(const char* name, Length T::*m, Range range, const char* doc) {
    const double default_multiple = (T{}.*m).automatic ? (T{}.*m).value : 1.0;
    return add(name, "length", "scan units | auto", range.text(), doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 Length v;
                 std::string error;
                 if (!n.IsScalar() || !parse_length(n.Scalar(), default_multiple, &v, &error)) {
                   is->add(n, p + ": expected a length (a number, 'auto' or 'auto*K'), got " + describe(n));
                 } else if (!range.contains(v.value)) {
                   is->add(n, p + ": must be " + range.text() + ", got " + n.Scalar());
                 } else {
                   t.*m = v;
                 }
               },
               [=](const T& t) { return (t.*m).text(); },
               [=](const T& t) {
                 return std::isfinite((t.*m).value) && range.contains((t.*m).value)
                            ? std::string()
                            : std::string(name) + ": must be " + (range.text().empty() ? "finite" : range.text()) +
                                  ", got " + (t.*m).text();
               });
  }

  Schema& option(const char* name, Eigen::Vector3d T::*m, const char* unit, const char* doc) {
    return add(name, "vector3", unit, "", doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 Eigen::Vector3d v;
                 bool ok = n.IsSequence() && n.size() == 3;
                 for (size_t i = 0; ok && i < 3; ++i) ok = n[i].IsScalar() && parse_double(n[i].Scalar(), &v[i]);
                 if (!ok) {
                   is->add(n, p + ": expected a list of 3 numbers, got " + describe(n));
                 } else {
                   t.*m = v;
                 }
               },
               [=](const T& t) {
                 const auto& v = t.*m;
                 return "[" + format_number(v.x()) + ", " + format_number(v.y()) + ", " + format_number(v.z()) + "]";
               });
  }

  // An axis-aligned box (AxisBox), default none.
  Schema& option(const char* name, AxisBox T::*m, const char* unit, const char* doc) {
    return add(
        name, "box", unit, "min <= max per axis", doc,
        [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
          AxisBox v;
          if (decode_axis_box(n, p, &v, is)) t.*m = v;
        },
        [=](const T& t) { return (t.*m).text(); });
  }

  // A list of scan-name pairs, in YAML `[[a, b], [c, d]]`. Names are checked by the stage, which
  // knows the scans.
  Schema& option(const char* name, std::vector<std::pair<std::string, std::string>> T::*m, const char* doc) {
    return add(name, "pair list", "", "", doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 std::vector<std::pair<std::string, std::string>> v;
                 bool ok = n.IsSequence();
                 for (size_t i = 0; ok && i < n.size(); ++i) {
                   ok = n[i].IsSequence() && n[i].size() == 2 && n[i][0].IsScalar() && n[i][1].IsScalar();
                   if (ok) v.emplace_back(n[i][0].Scalar(), n[i][1].Scalar());
                 }
                 if (!ok) {
                   is->add(n, p + ": expected a list of [scan, scan] pairs, got " + describe(n));
                 } else {
                   t.*m = v;
                 }
               },
               [=](const T& t) {
                 std::string text = "[";
                 for (const auto& [a, b] : t.*m) text += (text.size() > 1 ? ", [" : "[") + a + ", " + b + "]";
                 return text + "]";
               });
  }

  // An enumeration spelled by name in YAML.
  template <class E>
  Schema& choice(const char* name, E T::*m, std::vector<std::pair<std::string, E>> names, const char* doc) {
    std::string choices;
    std::vector<std::string> spelled;
    for (const auto& [s, e] : names) {
      choices += (choices.empty() ? "" : " | ") + s;
      spelled.push_back(s);
    }
    return add(name, "choice", "", choices, doc,
               [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
                 if (n.IsScalar()) {
                   for (const auto& [s, e] : names) {
                     if (s == n.Scalar()) {
                       t.*m = e;
                       return;
                     }
                   }
                 }
                 is->add(n, p + ": expected one of " + choices + ", got " + describe(n) +
                                (n.IsScalar() ? did_you_mean(n.Scalar(), spelled) : ""));
               },
               [=](const T& t) {
                 for (const auto& [s, e] : names)
                   if (e == t.*m) return s;
                 return std::string("?");
               });
  }

  // A list of enumeration names, in YAML `[a, b]` (a single name stands for a one-item list).
  // Each name may appear once; the order is kept. An empty list is allowed.
  template <class E>
  Schema& choice_list(const char* name, std::vector<E> T::*m, std::vector<std::pair<std::string, E>> names,
                      const char* doc) {
    std::string choices;
    std::vector<std::string> spelled;
    for (const auto& [s, e] : names) {
      choices += (choices.empty() ? "" : " | ") + s;
      spelled.push_back(s);
    }
    return add(
        name, "choice list", "", choices, doc,
        [=](T& t, const YAML::Node& n, const std::string& p, IssueList* is) {
          std::vector<YAML::Node> items;
          if (n.IsScalar()) {
            items.push_back(n);
          } else if (n.IsSequence()) {
            for (const auto& item : n) items.push_back(item);
          } else {
            is->add(n, p + ": expected a list of " + choices + ", got " + describe(n));
            return;
          }
          std::vector<E> v;
          std::vector<std::string> seen;
          bool ok = true;
          for (const auto& item : items) {
            const auto match = std::find_if(names.begin(), names.end(), [&](const auto& entry) {
              return item.IsScalar() && entry.first == item.Scalar();
            });
            if (match == names.end()) {
              is->add(item, p + ": expected one of " + choices + ", got " + describe(item) +
                                (item.IsScalar() ? did_you_mean(item.Scalar(), spelled) : ""));
              ok = false;
            } else if (std::find(seen.begin(), seen.end(), match->first) != seen.end()) {
              is->add(item, p + ": '" + match->first + "' is listed twice");
              ok = false;
            } else {
              seen.push_back(match->first);
              v.push_back(match->second);
            }
          }
          if (ok) t.*m = v;
        },
        [=](const T& t) {
          std::string text;
          for (const E& e : t.*m) {
            for (const auto& [s, value] : names) {
              if (value == e) text += (text.empty() ? "" : ", ") + s;
            }
          }
          return "[" + text + "]";
        });
  }

  // Decodes a section; unknown keys and bad values are appended to `issues`, leaving defaults.
  T decode(const YAML::Node& node, const std::string& path, IssueList* issues) const {
    T t{};
    if (!node || node.IsNull()) return t;
    if (!node.IsMap()) {
      issues->add(node, path + ": expected a mapping of options, got " + describe(node));
      return t;
    }
    std::vector<std::string> names;
    for (const auto& f : fields_) names.push_back(f.decl.name);
    // yaml-cpp keeps repeated keys; the second would silently win, so it is an issue.
    std::map<std::string, int> seen_at_line;
    for (const auto& kv : node) {
      const std::string key = kv.first.Scalar();
      const auto [seen, first] = seen_at_line.emplace(key, kv.first.Mark().line + 1);
      if (!first) {
        issues->add(kv.first, "duplicate option '" + key + "' in " + path + " (also at line " +
                                  std::to_string(seen->second) + ")");
        continue;
      }
      const Field* field = find(key);
      if (field == nullptr) {
        issues->add(kv.first, "unknown option '" + key + "' in " + path + did_you_mean(key, names));
        continue;
      }
      field->decode(t, kv.second, path + "." + key, issues);
    }
    return t;
  }

  // Decodes and throws ConfigError on any problem (for callers that hold an already validated node).
  T decode_or_throw(const YAML::Node& node, const std::string& file) const {
    IssueList issues(file);
    T t = decode(node, "stages." + section_, &issues);
    issues.throw_if_any();
    return t;
  }

  // The declared range of every numeric option, checked on options built in code (decode
  // checks them in YAML): "name: must be RANGE, got V" for the first option out of range (in
  // declaration order), "" when all are in range. Cross-field rules are the stage's own.
  std::string range_problem(const T& t) const {
    for (const auto& f : fields_) {
      if (!f.check) continue;
      std::string problem = f.check(t);
      if (!problem.empty()) return problem;
    }
    return "";
  }

  // Every option's decoded value as text, (name, value) sorted by name.
  std::vector<std::pair<std::string, std::string>> values(const T& t) const {
    std::vector<std::pair<std::string, std::string>> out;
    for (const auto& f : fields_) out.emplace_back(f.decl.name, f.text(t));
    // Sorted as canonical_text's "name=value" lines always were: by name followed by '='.
    std::sort(out.begin(), out.end(),
              [](const auto& a, const auto& b) { return a.first + "=" < b.first + "="; });
    return out;
  }

  // values() as "name=value" lines: the text whose digest decides a stage's staleness.
  std::string canonical_text(const T& t) const {
    std::string out;
    for (const auto& [name, value] : values(t)) out += name + "=" + value + "\n";
    return out;
  }

  const std::string& section() const override { return section_; }
  const std::string& doc() const override { return doc_; }
  std::vector<OptionDecl> declarations() const override {
    std::vector<OptionDecl> out;
    for (const auto& f : fields_) out.push_back(f.decl);
    return out;
  }
  void validate(const YAML::Node& node, const std::string& path, IssueList* issues) const override {
    decode(node, path, issues);
  }
  std::string canonical(const YAML::Node& node) const override {
    IssueList ignored("");
    return canonical_text(decode(node, "stages." + section_, &ignored));
  }

 private:
  struct Field {
    OptionDecl decl;
    std::function<void(T&, const YAML::Node&, const std::string&, IssueList*)> decode;
    std::function<std::string(const T&)> text;
    std::function<std::string(const T&)> check;  // numeric options: "" or what is out of range
  };

  Schema& add(const char* name, const char* type, const char* unit, std::string range, const char* doc,
              std::function<void(T&, const YAML::Node&, const std::string&, IssueList*)> decode,
              std::function<std::string(const T&)> text, std::function<std::string(const T&)> check = nullptr) {
    Field f{OptionDecl{name, type, text(T{}), unit, std::move(range), doc}, std::move(decode), std::move(text),
            std::move(check)};
    fields_.push_back(std::move(f));
    return *this;
  }

  const Field* find(const std::string& key) const {
    for (const auto& f : fields_)
      if (f.decl.name == key) return &f;
    return nullptr;
  }

  std::string section_;
  std::string doc_;
  std::vector<Field> fields_;
};


}  // namespace s2m
