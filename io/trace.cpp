// Reading one-dimensional breathing traces from text tables (see trace.hpp, docs/trace.md).
#include "io/trace.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <system_error>
#include <vector>

#include "io/errors.hpp"
#include "io/input_limits.hpp"

namespace phrenic::io {
namespace {

// ---- text ------------------------------------------------------------------------------------

std::string_view trimmed(std::string_view s) {
  const std::size_t first = s.find_first_not_of(" \t\r\n");
  if (first == std::string_view::npos) return {};
  return s.substr(first, s.find_last_not_of(" \t\r\n") - first + 1);
}

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out)
    if (c >= 'A' && c <= 'Z') c = char(c - 'A' + 'a');
  return out;
}

bool same_name(std::string_view a, std::string_view b) { return lower(a) == lower(b); }

// The field without a pair of surrounding quotes (" or '), trimmed inside and out.
std::string_view unquoted(std::string_view field) {
  field = trimmed(field);
  if (field.size() >= 2 && (field.front() == '"' || field.front() == '\'') && field.back() == field.front())
    field = trimmed(field.substr(1, field.size() - 2));
  return field;
}

// The fields of a line: split at `separator` outside quotes, or at runs of blanks when the
// separator is ' '.
std::vector<std::string_view> split(std::string_view line, char separator) {
  std::vector<std::string_view> fields;
  if (separator == ' ') {
    std::size_t i = 0;
    while (i < line.size()) {
      while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
      if (i == line.size()) break;
      const std::size_t start = i;
      while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
      fields.push_back(unquoted(line.substr(start, i - start)));
    }
    return fields;
  }
  char quote = 0;
  std::size_t start = 0;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '"' || c == '\'') {
      if (trimmed(line.substr(start, i - start)).empty()) quote = c;   // opening a quoted field
    } else if (c == separator) {
      fields.push_back(unquoted(line.substr(start, i - start)));
      start = i + 1;
    }
  }
  fields.push_back(unquoted(line.substr(start)));   // (an unclosed quote runs to the end)
  return fields;
}

// The field shortened for a message.
std::string shown(std::string_view field) {
  return field.size() > 40 ? std::string(field.substr(0, 40)) + "..." : std::string(field);
}

std::string fixed1(double x) {
  char text[64];
  std::snprintf(text, sizeof text, "%.1f", x);
  return text;
}

// ---- numbers ---------------------------------------------------------------------------------

enum class Parsed { Number, Missing, NonFinite, NotANumber, OutOfRange };

// The field as a double: from_chars (no locale), a leading '+' accepted, a decimal comma accepted
// when `decimal_comma` (one ',' and no '.'). "nan" and "inf" parse, and are reported NonFinite.
Parsed parse_number(std::string_view field, bool decimal_comma, double& value) {
  if (field.empty()) return Parsed::Missing;
  std::string text(field);
  if (decimal_comma && text.find('.') == std::string::npos) {
    const std::size_t comma = text.find(',');
    if (comma != std::string::npos && text.find(',', comma + 1) == std::string::npos) text[comma] = '.';
  }
  std::string_view digits = text;
  if (digits.size() > 1 && digits.front() == '+' && digits[1] != '-') digits.remove_prefix(1);
  const auto [end, error] = std::from_chars(digits.data(), digits.data() + digits.size(), value);
  if (error == std::errc::result_out_of_range && end == digits.data() + digits.size()) return Parsed::OutOfRange;
  if (error != std::errc() || end != digits.data() + digits.size()) return Parsed::NotANumber;
  return std::isfinite(value) ? Parsed::Number : Parsed::NonFinite;
}

// A clock time h:mm:ss.fff or m:ss.fff as seconds; NotANumber when it is not one.
Parsed parse_clock(std::string_view field, double& seconds) {
  std::vector<double> parts;
  std::size_t start = 0;
  for (std::size_t i = 0; i <= field.size(); ++i) {
    if (i < field.size() && field[i] != ':') continue;
    double part;
    const std::string_view piece = field.substr(start, i - start);
    if (piece.empty() || piece.front() == '-' || piece.front() == '+' ||
        parse_number(piece, false, part) != Parsed::Number)
      return Parsed::NotANumber;
    parts.push_back(part);
    start = i + 1;
  }
  if (parts.size() < 2 || parts.size() > 3) return Parsed::NotANumber;
  seconds = 0;
  for (const double part : parts) seconds = seconds * 60 + part;
  return Parsed::Number;
}

// A time field: a number, or a clock time when it holds a ':'.
Parsed parse_time(std::string_view field, bool decimal_comma, double& value, bool& clock) {
  clock = field.find(':') != std::string_view::npos;
  return clock ? parse_clock(field, value) : parse_number(field, decimal_comma, value);
}

// Whether the field reads as a value (a number, nan/inf, or a clock time): a header has none.
bool reads_as_value(std::string_view field, bool decimal_comma) {
  double v;
  bool clock;
  const Parsed p = parse_time(field, decimal_comma, v, clock);
  return p == Parsed::Number || p == Parsed::NonFinite;
}

// Whether `name` holds the word `word`: a maximal run of letters, compared in lower case.
bool has_word(std::string_view name, std::string_view word) {
  const std::string text = lower(name);
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && !(text[i] >= 'a' && text[i] <= 'z')) ++i;
    const std::size_t start = i;
    while (i < text.size() && text[i] >= 'a' && text[i] <= 'z') ++i;
    if (i > start && std::string_view(text).substr(start, i - start) == word) return true;
  }
  return false;
}

// ---- the table -------------------------------------------------------------------------------

struct Line {
  std::size_t number;             // from 1, counting every line of the file
  std::string_view text;
};

struct Table {
  char separator = ',';
  bool decimal_comma = false;
  bool header = false;
  bool extmarker = false;
  std::vector<std::string> names;   // as written, or "1", "2", ... without a header
  std::vector<std::string> units;   // a units line under the header, or empty
  std::vector<Line> rows;           // the data lines
};

// The lines that hold something: not blank, not a '#' comment.
std::vector<Line> content_lines(std::string_view text) {
  if (text.size() >= 3 && text.substr(0, 3) == "\xEF\xBB\xBF") text.remove_prefix(3);   // UTF-8 BOM
  std::vector<Line> lines;
  std::size_t number = 0, pos = 0;
  while (pos < text.size()) {
    std::size_t end = text.find('\n', pos);
    if (end == std::string_view::npos) end = text.size();
    ++number;
    const std::string_view line = trimmed(text.substr(pos, end - pos));
    if (!line.empty() && line.front() != '#') lines.push_back({number, line});
    pos = end + 1;
  }
  return lines;
}

char separator_of(std::string_view line) {
  if (line.find(';') != std::string_view::npos) return ';';
  if (line.find(',') != std::string_view::npos) return ',';
  if (line.find('\t') != std::string_view::npos) return '\t';
  return ' ';
}

std::string column_list(const std::vector<std::string>& names) {
  std::string list;
  for (const std::string& name : names) list += (list.empty() ? "" : ", ") + name;
  return list;
}

Table table_of(const std::string& path, std::string_view text) {
  const std::vector<Line> lines = content_lines(text);
  if (lines.empty()) throw InputError(path + ": empty (expected columns of numbers: a time and a signal)");
  Table table;
  table.separator = separator_of(lines[0].text);
  table.decimal_comma = table.separator != ',';
  const std::vector<std::string_view> first = split(lines[0].text, table.separator);
  std::size_t values = 0;
  for (const std::string_view field : first) values += reads_as_value(field, table.decimal_comma);
  table.header = values == 0;
  std::size_t next = 0;
  if (table.header) {
    for (std::size_t k = 0; k < first.size(); ++k)
      table.names.push_back(first[k].empty() ? "(column " + std::to_string(k + 1) + ")" : std::string(first[k]));
    next = 1;
    // a line of units under the header: nothing in it reads as a value
    if (lines.size() > 1) {
      const std::vector<std::string_view> second = split(lines[1].text, table.separator);
      bool any = false;
      for (const std::string_view field : second) any = any || reads_as_value(field, table.decimal_comma);
      if (!any) {
        for (const std::string_view field : second) table.units.emplace_back(field);
        next = 2;
      }
    }
  } else {
    for (std::size_t k = 0; k < first.size(); ++k) table.names.push_back(std::to_string(k + 1));
  }
  if (table.names.size() < 2)
    throw InputError(path + ":" + std::to_string(lines[0].number) + ": " + std::to_string(table.names.size()) +
                     " column (expected a time column and a signal column, separated by ';', ',', tabs or blanks)");
  static const char* const extmarker[] = {"Frame", "Timestamp", "x", "y", "z"};
  table.extmarker = table.header && table.separator == ';' && table.names.size() == 5;
  for (std::size_t k = 0; table.extmarker && k < 5; ++k) table.extmarker = same_name(table.names[k], extmarker[k]);
  table.rows.assign(lines.begin() + long(next), lines.end());
  return table;
}

// The index of the column named `name` (exactly, else in any case), or nothing.
std::optional<std::size_t> find_column(const std::vector<std::string>& names, std::string_view name) {
  for (std::size_t k = 0; k < names.size(); ++k)
    if (names[k] == name) return k;
  for (std::size_t k = 0; k < names.size(); ++k)
    if (same_name(names[k], name)) return k;
  return std::nullopt;
}

// ---- rows ------------------------------------------------------------------------------------

enum Cause { MissingField, NonFinite, Sentinel, NotIncreasing, Causes };
const char* const cause_names[Causes] = {"missing field", "non-finite", "all-zero sentinel", "time not increasing"};

struct Skipped {
  std::size_t count[Causes] = {};
  std::vector<std::size_t> lines[Causes];   // the first few lines of each cause

  void add(Cause cause, std::size_t line) {
    ++count[cause];
    if (lines[cause].size() < 3) lines[cause].push_back(line);
  }
  std::size_t total() const {
    std::size_t n = 0;
    for (const std::size_t c : count) n += c;
    return n;
  }
  // "skipped 3 rows: 1 all-zero sentinel (line 2222), 2 non-finite (lines 5, 9)"
  std::string summary() const {
    std::string text = "skipped " + std::to_string(total()) + (total() == 1 ? " row: " : " rows: ");
    bool first = true;
    for (int c = 0; c < Causes; ++c) {
      if (count[c] == 0) continue;
      text += (first ? "" : ", ") + std::to_string(count[c]) + " " + cause_names[c];
      text += count[c] == 1 ? " (line " : " (lines ";
      for (std::size_t i = 0; i < lines[c].size(); ++i) text += (i ? ", " : "") + std::to_string(lines[c][i]);
      text += count[c] > lines[c].size() ? ", ...)" : ")";
      first = false;
    }
    return text;
  }
};

struct Rows {
  std::vector<double> t;
  std::vector<std::vector<double>> values;   // one vector per candidate column
};

// The gap rule: a step longer than max(1 s, 10 × the median step) splits the record; the longest
// piece in time is kept (the first of equals), and a warning says what was dropped.
void keep_longest_piece(Rows& rows, std::vector<std::string>& warnings) {
  const std::size_t n = rows.t.size();
  std::vector<double> steps(n - 1);
  for (std::size_t i = 0; i + 1 < n; ++i) steps[i] = rows.t[i + 1] - rows.t[i];
  std::vector<double> sorted = steps;
  std::nth_element(sorted.begin(), sorted.begin() + long(sorted.size() / 2), sorted.end());
  const double limit = std::max(1.0, 10 * sorted[sorted.size() / 2]);
  std::vector<std::size_t> starts = {0};   // the first row of each piece
  for (std::size_t i = 0; i + 1 < n; ++i)
    if (steps[i] > limit) starts.push_back(i + 1);
  if (starts.size() == 1) return;
  starts.push_back(n);
  std::size_t best = 0;
  auto duration = [&](std::size_t p) { return rows.t[starts[p + 1] - 1] - rows.t[starts[p]]; };
  for (std::size_t p = 1; p + 1 < starts.size(); ++p)
    if (duration(p) > duration(best)) best = p;
  const std::size_t first = starts[best], last = starts[best + 1];   // [first, last)
  const std::size_t gaps = starts.size() - 2;
  if (gaps == 1) {
    const std::size_t at = starts[1] - 1;   // the last row before the gap
    std::string text = "a " + fixed1(steps[at]) + " s gap at t = " + fixed1(rows.t[at]) + " s: ";
    if (best == 0)
      text += "kept the " + fixed1(duration(0)) + " s before it, dropped the " + fixed1(duration(1)) +
              " s after it (" + std::to_string(n - starts[1]) + " rows)";
    else
      text += "dropped the " + fixed1(duration(0)) + " s before it (" + std::to_string(starts[1]) +
              " rows), kept the " + fixed1(duration(1)) + " s after it";
    warnings.push_back(text);
  } else {
    std::size_t largest = starts[1] - 1;
    for (std::size_t p = 2; p + 1 < starts.size(); ++p)
      if (steps[starts[p] - 1] > steps[largest]) largest = starts[p] - 1;
    warnings.push_back(std::to_string(gaps) + " gaps longer than " + fixed1(limit) + " s (the largest " +
                       fixed1(steps[largest]) + " s at t = " + fixed1(rows.t[largest]) + " s): kept the " +
                       fixed1(duration(best)) + " s from t = " + fixed1(rows.t[first]) + " s to " +
                       fixed1(rows.t[last - 1]) + " s, dropped " + std::to_string(n - (last - first)) +
                       " rows in the " + std::to_string(gaps) + " other pieces");
  }
  rows.t = std::vector<double>(rows.t.begin() + long(first), rows.t.begin() + long(last));
  for (auto& v : rows.values) v = std::vector<double>(v.begin() + long(first), v.begin() + long(last));
}

}  // namespace

Trace read_trace(const std::string& path, const TraceReadOptions& options) {
  const std::string text = read_input_file(path, "trace");
  check_line_lengths(path, text);
  const Table table = table_of(path, text);
  const std::vector<std::string>& names = table.names;

  // the time column
  std::size_t time = 0;
  if (!options.time_column.empty()) {
    const auto found = find_column(names, options.time_column);
    if (!found)
      throw InputError(path + ": no time column '" + options.time_column + "' (the columns are: " +
                       column_list(names) + ")");
    time = *found;
  } else if (table.extmarker) {
    time = 1;
  } else {
    for (std::size_t k = 0; k < names.size(); ++k)
      if (table.header && lower(names[k]).find("time") != std::string::npos) {
        time = k;
        break;
      }
  }
  const std::string unit = time < table.units.size() ? table.units[time] : "";
  const bool milliseconds = same_name(names[time], "Timestamp") || has_word(names[time], "ms") || has_word(unit, "ms");

  // the signal column, or for ExtMarker by default the candidates x, y, z
  std::vector<std::size_t> candidates;
  if (!options.column.empty()) {
    const auto found = find_column(names, options.column);
    if (!found)
      throw InputError(path + ": no column '" + options.column + "' (the columns are: " + column_list(names) + ")");
    candidates = {*found};
  } else if (table.extmarker) {
    for (std::size_t k = 2; k < 5; ++k)
      if (k != time) candidates.push_back(k);
  } else {
    const auto resp = find_column(names, "RESP");
    if (resp && *resp != time) {
      candidates = {*resp};
    } else {
      for (std::size_t k = 0; k < names.size() && candidates.empty(); ++k)
        if (k != time) candidates = {k};
    }
  }
  if (candidates.size() == 1 && candidates[0] == time)
    throw InputError(path + ": the signal column '" + names[time] + "' is also the time column");

  // the rows
  Rows rows;
  rows.values.resize(candidates.size());
  Skipped skipped;
  std::size_t first_back = 0;   // the first line whose time goes back
  for (const Line& line : table.rows) {
    const std::vector<std::string_view> fields = split(line.text, table.separator);
    const std::string where = path + ":" + std::to_string(line.number) + ": ";
    auto fail = [&](std::size_t column, std::string_view field, Parsed p) {
      throw InputError(where + "column '" + names[column] + "': '" + shown(field) + "' " +
                       (p == Parsed::OutOfRange ? "is beyond the range of a double" : "is not a number"));
    };
    bool missing = false, non_finite = false;
    double t = 0;
    if (time < fields.size()) {
      bool clock;
      const Parsed p = parse_time(fields[time], table.decimal_comma, t, clock);
      if (p == Parsed::NotANumber || p == Parsed::OutOfRange) fail(time, fields[time], p);
      missing = p == Parsed::Missing;
      non_finite = p == Parsed::NonFinite;
      if (milliseconds && !clock) t /= 1000;
    } else {
      missing = true;
    }
    std::vector<double> v(candidates.size());
    for (std::size_t c = 0; c < candidates.size(); ++c) {
      if (candidates[c] >= fields.size()) {
        missing = true;
        continue;
      }
      const Parsed p = parse_number(fields[candidates[c]], table.decimal_comma, v[c]);
      if (p == Parsed::NotANumber || p == Parsed::OutOfRange) fail(candidates[c], fields[candidates[c]], p);
      missing = missing || p == Parsed::Missing;
      non_finite = non_finite || p == Parsed::NonFinite;
    }
    if (missing) {
      skipped.add(MissingField, line.number);
      continue;
    }
    if (non_finite) {
      skipped.add(NonFinite, line.number);
      continue;
    }
    if (table.extmarker) {
      bool zero = true;
      for (const std::string_view field : fields) {
        double x;
        zero = zero && parse_number(field, true, x) == Parsed::Number && x == 0;
      }
      if (zero) {
        skipped.add(Sentinel, line.number);
        continue;
      }
    }
    if (!rows.t.empty() && !(t > rows.t.back())) {
      if (first_back == 0) first_back = line.number;
      skipped.add(NotIncreasing, line.number);
      continue;
    }
    rows.t.push_back(t);
    for (std::size_t c = 0; c < candidates.size(); ++c) rows.values[c].push_back(v[c]);
  }
  if (skipped.count[NotIncreasing] > 2 && skipped.count[NotIncreasing] * 10 > table.rows.size())
    throw InputError(path + ":" + std::to_string(first_back) + ": the time goes back on " +
                     std::to_string(skipped.count[NotIncreasing]) + " of " + std::to_string(table.rows.size()) +
                     " rows, from this line on (a clock reset, or not the time column? the columns are: " +
                     column_list(names) + ")");
  if (rows.t.size() < 2)
    throw InputError(path + ": fewer than 2 usable rows (" + std::to_string(rows.t.size()) + " usable of " +
                     std::to_string(table.rows.size()) + " data rows" +
                     (skipped.total() ? "; " + skipped.summary() : std::string()) + ")");

  Trace trace;
  trace.path = path;
  trace.time_column = names[time];
  if (skipped.total()) trace.warnings.push_back(skipped.summary());
  keep_longest_piece(rows, trace.warnings);

  // of several candidates, the one with the largest robust range p95 − p5 (the first of equals)
  std::size_t chosen = 0;
  double widest = -1;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    const double range = quantile(rows.values[c], 0.95) - quantile(rows.values[c], 0.05);
    if (range > widest) {
      widest = range;
      chosen = c;
    }
  }
  trace.column = names[candidates[chosen]];
  trace.t = std::move(rows.t);
  trace.value = std::move(rows.values[chosen]);
  return trace;
}

double quantile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  const double x = p * double(v.size() - 1);
  const std::size_t i = std::size_t(x);
  if (i + 1 >= v.size()) return v.back();
  return v[i] + (x - double(i)) * (v[i + 1] - v[i]);
}

}  // namespace phrenic::io
