// sprune: the reverse pruning order (paper section 2.1).
//
// Elements are stored sorted so that any prefix is the set that survives
// pruning to that fraction. The order must not correlate with position,
// size, orientation or colour.
#pragma once

#include <span>
#include <string>
#include <vector>

#include "sprune/common.h"

namespace sprune {

enum class order_method : uint32_t {
    random = 0,      // a seeded random permutation
    stratified = 1   // every prefix is spread evenly over the object in space
};
inline constexpr enum_name<order_method> order_method_names[] = {
    {order_method::stratified, "stratified"}, {order_method::random, "random"}};
const char* to_string(order_method method);
order_method parse_order_method(const std::string& text);  // a name above; throws error

// Returns a permutation of [0, points.size()): result[i] is the index of
// the element placed i-th. Depends only on the points, the method and the
// seed (deterministic across platforms and thread counts).
// stratified: a balanced k-d tree is built over the points (median split on
// the longest side of each node), and each node's order is the proportional
// merge of its children's orders, with a random phase per merge. A prefix of
// m elements then holds within one element of m * (node size / n) elements
// of every node: it is stratified at every scale of the tree.
std::vector<uint32_t> pruning_order(std::span<const vec3f> points, order_method method,
                                    uint64_t seed);

}  // namespace sprune
