// Parsing text (compute/base/parse.h): a number is the whole token or nothing, and a comma-separated
// list is numbers only, every item of it.
#include "base/parse.h"

#include <cstdint>
#include <vector>

#include <gtest/gtest.h>

namespace btf {
namespace {

TEST(ParseNumber, TheWholeTokenOrNothing) {
    EXPECT_EQ(parse_number<uint32_t>("42"), 42u);
    EXPECT_EQ(parse_number<double>("-0.5"), -0.5);
    EXPECT_FALSE(parse_number<uint32_t>("42x"));
    EXPECT_FALSE(parse_number<uint32_t>(" 42"));
    EXPECT_FALSE(parse_number<uint32_t>(""));
    EXPECT_FALSE(parse_number<uint32_t>("-1"));
    EXPECT_FALSE(parse_number<uint8_t>("256"));
}

TEST(ParseNumberList, EveryItemANumberInOrder) {
    EXPECT_EQ(parse_number_list<uint32_t>("1,2,4"), (std::vector<uint32_t>{1, 2, 4}));
    EXPECT_EQ(parse_number_list<double>("30"), (std::vector<double>{30}));
    EXPECT_EQ(parse_number_list<double>("30,-45.5"), (std::vector<double>{30, -45.5}));
    for (const char* bad : {"", ",", "1,", ",1", "1,,2", "1, 2", "1;2", "a,1"})
        EXPECT_FALSE(parse_number_list<uint32_t>(bad)) << "'" << bad << "'";
}

}  // namespace
}  // namespace btf
