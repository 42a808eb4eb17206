// The enums' name tables (common.h's enum_name): each name parses back to
// its value, every value has a name, and a bad name's error lists the names.
#include <gtest/gtest.h>

#include <set>
#include <string>
#include <string_view>

#include "sprune/elements.h"
#include "sprune/order.h"
#include "sprune/prune.h"
#include "sprune/render/render.h"
#include "test_util.h"

namespace sprune {
namespace {

using sprune::testing::error_message;

// Every entry of table: to_string gives its name, parse its value; names unique.
template <class Enum, size_t N, class Parse>
void expect_round_trip(const enum_name<Enum> (&table)[N], Parse parse) {
    std::set<std::string> names;
    for (const enum_name<Enum>& entry : table) {
        EXPECT_STREQ(to_string(entry.value), entry.name);
        EXPECT_EQ(parse(entry.name), entry.value) << entry.name;
        names.insert(entry.name);
    }
    EXPECT_EQ(names.size(), N);
}

TEST(Names, EveryTableRoundTrips) {
    expect_round_trip(contrast_mode_names, parse_contrast_mode);
    expect_round_trip(compact_mode_names, parse_compact_mode);
    expect_round_trip(instancing_mode_names, parse_instancing_mode);
    expect_round_trip(fade_mode_names, parse_fade_mode);
    expect_round_trip(order_method_names, parse_order_method);
    expect_round_trip(scale_mode_names, parse_scale_mode);
    // Every value of each enum is in its table.
    EXPECT_EQ(std::size(contrast_mode_names), 3u);
    EXPECT_EQ(std::size(compact_mode_names), 3u);
    EXPECT_EQ(std::size(instancing_mode_names), 3u);
    EXPECT_EQ(std::size(fade_mode_names), 2u);
    EXPECT_EQ(std::size(order_method_names), 2u);
    EXPECT_EQ(std::size(scale_mode_names), 3u);
}

// One wording for every parser: "WHAT must be A, B or C (got 'TEXT')",
// exact and case-sensitive.
TEST(Names, ParseErrorsListTheNames) {
    EXPECT_EQ(error_message([] { parse_contrast_mode("full"); }),
              "contrast must be off, albedo or shaded (got 'full')");
    EXPECT_EQ(error_message([] { parse_compact_mode("yes"); }), "compact must be auto, on or off (got 'yes')");
    EXPECT_EQ(error_message([] { parse_instancing_mode("Auto"); }),
              "instancing must be auto, on or off (got 'Auto')");
    EXPECT_EQ(error_message([] { parse_fade_mode(""); }), "fade must be area or opacity (got '')");
    EXPECT_EQ(error_message([] { parse_order_method("sorted"); }),
              "order must be stratified or random (got 'sorted')");
    EXPECT_EQ(error_message([] { parse_scale_mode("wide"); }),
              "scale mode must be auto, width or uniform (got 'wide')");
}

TEST(Names, GenericHelpers) {
    constexpr enum_name<bool> one[] = {{true, "yes"}};
    constexpr enum_name<int> three[] = {{1, "a"}, {2, "b"}, {3, "c"}};
    EXPECT_EQ(name_list(one), "yes");
    EXPECT_EQ(name_list(three), "a, b or c");
    static_assert(std::string_view(name_of(three, 2)) == "b");
    EXPECT_STREQ(name_of(three, 7), "?");  // a value the table lacks
    EXPECT_EQ(parse_name(three, "c", "letter"), 3);
    EXPECT_EQ(error_message([&] { parse_name(three, "d", "letter"); }), "letter must be a, b or c (got 'd')");
    EXPECT_STREQ(to_string(static_cast<contrast_mode>(9)), "?");
}

}  // namespace
}  // namespace sprune
