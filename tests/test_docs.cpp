// docs/commands/ against the program: every subcommand has a page, and every
// flag its --help lists is in its page's flag table with the same default.
#include <gtest/gtest.h>

#include <filesystem>
#include <regex>
#include <string>
#include <vector>

#include "cli_util.h"

namespace {

using sprune::testing::run_sprune;
using sprune::testing::slurp;
using sprune::testing::split;
using sprune::testing::temp_dir;

std::string trim(const std::string& text) {
    const size_t first = text.find_first_not_of(' ');
    if (first == std::string::npos) return "";
    return text.substr(first, text.find_last_not_of(' ') - first + 1);
}

// The lines of one section ("Options:", "Subcommands:") of a --help text.
std::vector<std::string> help_section(const std::string& help, const std::string& title) {
    std::vector<std::string> lines;
    bool inside = false;
    for (const std::string& line : split(help, '\n')) {
        if (line == title) {
            inside = true;
        } else if (inside && !line.empty() && line[0] != ' ') {
            break;
        } else if (inside && !line.empty()) {
            lines.push_back(line);
        }
    }
    return lines;
}

std::vector<std::string> subcommands(const std::string& help) {
    std::vector<std::string> names;
    for (const std::string& line : help_section(help, "Subcommands:"))
        names.push_back(trim(line).substr(0, trim(line).find(' ')));
    return names;
}

struct help_flag {
    std::string name;          // "--leaves"
    std::string default_text;  // "320000", or empty when --help gives none
};

// "  --leaves UINT=320000   number of leaves" and "  -o,--output TEXT REQUIRED":
// the long name, and the default after '=' (a list's "[2,3]" as "2 3").
std::vector<help_flag> flags(const std::string& help) {
    static const std::regex option(R"(^  (-[a-z],)?(--[a-z0-9-]+)(\{[a-z]+\})?( [A-Z]+(:[^=]*)?(=(\S+))?)?)");
    std::vector<help_flag> result;
    for (const std::string& line : help_section(help, "Options:")) {
        std::smatch m;
        if (!std::regex_search(line, m, option) || m[2] == "--help") continue;
        std::string value = m[7];
        if (value.size() >= 2 && value.front() == '[' && value.back() == ']') {
            value = value.substr(1, value.size() - 2);
            for (char& ch : value)
                if (ch == ',') ch = ' ';
        }
        result.push_back({m[2], value});
    }
    return result;
}

// The page's part about one subcommand: from "## sprune CMD SUB" to the next
// "## "; "" when it has no such heading.
std::string page_section(const std::string& page, const std::string& heading) {
    const size_t start = page.find("\n" + heading + "\n");
    if (start == std::string::npos) return "";
    const size_t end = page.find("\n## ", start + 1);
    return page.substr(start, end == std::string::npos ? std::string::npos : end - start);
}

// The default cell of the flag table row for flag ("| `--leaves N` | 320000 | ..."),
// or "(no row)".
std::string table_default(const std::string& text, const std::string& flag) {
    const std::regex row("^\\| `(-[a-z], )?" + flag + "(?![a-z0-9-])[^|]*\\|([^|]*)\\|");
    for (const std::string& line : split(text, '\n')) {
        std::smatch m;
        if (std::regex_search(line, m, row)) return trim(m[2]);
    }
    return "(no row)";
}

// Checks one command and its subcommands; counts the flags checked.
void check_command(const std::vector<std::string>& words, const std::string& page, const std::string& page_name,
                   const temp_dir& dir, size_t& checked) {
    std::string args;
    for (const std::string& word : words) args += word + " ";
    const sprune::testing::run_result help = run_sprune(args + "--help", dir);
    ASSERT_EQ(help.code, 0) << args << help.err;
    const std::vector<std::string> subs = subcommands(help.out);
    for (const std::string& sub : subs) {
        std::vector<std::string> deeper = words;
        deeper.push_back(sub);
        check_command(deeper, page, page_name, dir, checked);
    }
    // A command's page is about it; a subcommand ("generate plant") has a
    // section of its own page, which must be there.
    std::string section = page;
    if (words.size() > 1) {
        const std::string heading = "## sprune " + trim(args);
        section = page_section(page, heading);
        if (section.empty()) {
            ADD_FAILURE() << page_name << " has no heading \"" << heading << "\"";
            return;
        }
    }
    for (const help_flag& flag : flags(help.out)) {
        const std::string cell = table_default(section, flag.name);
        ++checked;
        EXPECT_NE(cell, "(no row)") << page_name << " has no row for `sprune " << args << flag.name << "`";
        if (!flag.default_text.empty() && cell != "(no row)") {
            EXPECT_EQ(cell, flag.default_text) << page_name << ": the default of `sprune " << args << flag.name << "`";
        }
    }
}

TEST(Docs, EveryCommandHasAPageWithEveryFlagAndItsDefault) {
    temp_dir dir("docs");
    const sprune::testing::run_result top = run_sprune("--help", dir);
    ASSERT_EQ(top.code, 0) << top.err;
    const std::vector<std::string> commands = subcommands(top.out);
    ASSERT_GE(commands.size(), 10u) << top.out;
    const std::string folder = std::string(SPRUNE_SOURCE_DIR) + "/docs/commands/";
    const std::string index = slurp(std::string(SPRUNE_SOURCE_DIR) + "/docs/README.md");
    size_t checked = 0;
    for (const std::string& command : commands) {
        const std::string page_name = "docs/commands/" + command + ".md";
        ASSERT_TRUE(std::filesystem::is_regular_file(folder + command + ".md")) << page_name << " is missing";
        EXPECT_NE(index.find("(commands/" + command + ".md)"), std::string::npos)
            << "docs/README.md does not link " << page_name;
        check_command({command}, slurp(folder + command + ".md"), page_name, dir, checked);
    }
    // The --help parsing found the flags (render alone has over 40).
    EXPECT_GE(checked, 100u);
}

}  // namespace
