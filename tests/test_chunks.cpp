// Objects that span many distances (chunks.h): near chunks keep everything,
// far chunks keep u(z) of their elements and their area, a far object gives
// what one plan gives, and the grass field that needs it.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <nlohmann/json.hpp>
#include <numbers>
#include <vector>

#include "cli_util.h"
#include "sprune/chunks.h"
#include "sprune/field.h"
#include "sprune/pipeline.h"
#include "sprune/random.h"
#include "test_util.h"

using namespace sprune;
using namespace sprune::testing;

namespace {

// A strip of flat rectangles on the ground, x in [-1, 1], y in [0, length]:
// planar elements, so scaling across their axis scales their area exactly by
// s and area tests need no allowance for bending. Varied size and colour.
struct strip_object {
    element_set set;
    file_info info;
    element_prefix prefix;  // the whole object
};

strip_object make_strip(uint64_t n, float length, order_method order) {
    mesh m;
    splitmix64 bits{12345};
    auto range = [&](float a, float b) { return a + (b - a) * bits.next_float(); };
    for (uint64_t i = 0; i < n; ++i) {
        vec3f c{range(-1, 1), range(0, length), 0};
        float angle = range(0, 3.14f), len = range(0.02f, 0.04f), w = 0.3f * len;
        vec3f along{std::cos(angle) * len / 2, std::sin(angle) * len / 2, 0};
        vec3f across{-std::sin(angle) * w / 2, std::cos(angle) * w / 2, 0};
        uint32_t first = uint32_t(m.positions.size());
        for (vec3f p : {c - along - across, c + along - across, c + along + across, c - along + across}) {
            m.positions.push_back(p);
            m.colors.push_back({range(0.05f, 0.3f), range(0.2f, 0.6f), range(0.0f, 0.1f)});
        }
        m.face_sizes.push_back(4);
        for (uint32_t v = 0; v < 4; ++v) m.face_indices.push_back(first + v);
    }
    strip_object s;
    prepare_params prepare;
    prepare.order = order;
    prepare.seed = 7;
    s.set = prepare_elements(m, prepare);
    s.info.element_count = s.set.elements.size();
    s.info.face_count = s.set.faces.size();
    s.info.vertex_count = s.set.vertices.size();
    s.info.bounds = s.set.bounds();
    s.info.types = s.set.types;
    s.info.order = order;
    s.prefix = {s.set.elements, s.set.faces, s.set.vertices, {}, {}};
    return s;
}

// The camera of the tests: 1 m before the strip's near end, 0.5 m up.
chunk_view strip_view() {
    chunk_view v;
    v.camera = {0, -1, 0.5f};
    return v;
}

double face_area(const face& f, std::span<const vertex> vertices) {
    auto tri = [&](uint32_t a, uint32_t b, uint32_t c) {
        vec3f p = vertices[a].position, q = vertices[b].position, r = vertices[c].position;
        return 0.5 * double(length(cross(q - p, r - p)));
    };
    return tri(f.v[0], f.v[1], f.v[2]) + (f.is_triangle() ? 0 : tri(f.v[0], f.v[2], f.v[3]));
}

// The prefix ranks of chunk c's members, from a layout's members.
std::vector<uint32_t> members_of(const chunk_layout& layout, const chunk& c) {
    return {layout.members.begin() + c.first_member, layout.members.begin() + c.first_member + c.elements};
}

// The z a chunk should have, computed here from its own members rather than
// taken from its plan: the distance from the camera to the centre of its
// members' pivots' bounds, the world element size sqrt(total area / n).
double expected_z(const strip_object& s, const chunk_view& view, const std::vector<uint32_t>& ranks) {
    bounds3f b;
    for (uint32_t r : ranks) b.add(s.set.elements[r].pivot);
    double total = 0;
    for (const auto& t : s.set.types) total += t.total_area;
    double size = std::sqrt(total / double(s.set.elements.size()));
    double pixel = 2 * std::tan(view.fov_deg * std::numbers::pi / 360) / view.height_px;
    return double(length(b.center() - view.camera)) * pixel / size;
}

}  // namespace

// Near the camera z < 1, so u = 1: every element kept, bit for bit. Far away
// each chunk keeps those of its m members whose rank is below K = ceil((u + t) n),
// u from equation 1 at the chunk's own distance. With a random order a
// chunk's members are a random m of the P read, so its kept count is
// hypergeometric: mean m K / P, standard deviation at most sqrt(m p (1 - p)),
// p = K / P. Allowed: 5 standard deviations and the one element of rounding
// (a chance of about 6e-7 per chunk of a false failure).
TEST(Chunks, NearKeepsAllFarKeepsU) {
    for (order_method order : {order_method::random, order_method::stratified}) {
        strip_object s = make_strip(200000, 400, order);
        chunk_view view = strip_view();
        prune_params params;
        uint64_t read = chunked_prefix_count(s.info, view, params);
        ASSERT_EQ(read, s.info.element_count) << "the near end is at z < 1: all of it is read";
        chunk_layout layout = form_chunks(s.info, s.prefix, view, params, {});
        chunked_result result = build_chunks(layout, s.prefix);
        ASSERT_GT(result.chunks.size(), 20u);
        int near = 0, far = 0;
        for (size_t c = 0; c < result.chunks.size(); ++c) {
            const chunk& ch = result.chunks[c];
            std::vector<uint32_t> ranks = members_of(layout, layout.chunks[c]);
            double z = expected_z(s, view, ranks);
            EXPECT_NEAR(ch.plan.z, z, 1e-6 * z);
            double u = unpruned_fraction(z, params.h);
            if (z <= 1) {
                ++near;
                ASSERT_EQ(ch.kept, ch.elements) << "chunk " << c << " at z " << z;
                continue;
            }
            if (u > 0.5) continue;  // the test is about the far part
            ++far;
            transition_region region = make_transition(u, params.transition);
            double K = double(kept_count(region, s.info.element_count));
            double m = double(ch.elements), p = K / double(read);
            double mean = m * p, sd = std::sqrt(m * p * (1 - p));
            EXPECT_NEAR(double(ch.kept), mean, 5 * sd + 1)
                << "chunk " << c << ": z " << z << ", u " << u << ", " << ch.elements << " elements";
        }
        EXPECT_GT(near, 5);
        EXPECT_GT(far, 3);
    }
}

// What u = 1 keeps is exactly the input: each near chunk's output faces,
// through the remapped indices, are its members' faces on their vertices.
TEST(Chunks, NearChunksAreTheInputBitForBit) {
    strip_object s = make_strip(50000, 100, order_method::stratified);
    chunk_view view = strip_view();
    chunk_layout layout = form_chunks(s.info, s.prefix, view, {}, {});
    chunked_result result = build_chunks(layout, s.prefix);
    int checked = 0;
    for (size_t c = 0; c < result.chunks.size(); ++c) {
        const chunk& ch = result.chunks[c];
        if (ch.plan.region.u < 1) continue;
        uint64_t f = ch.first_face;
        for (uint32_t rank : members_of(layout, layout.chunks[c])) {
            const element_record& e = s.set.elements[rank];
            for (uint32_t k = 0; k < e.face_count; ++k, ++f) {
                const face& in = s.set.faces[e.first_face + k];
                const face& out = result.faces[f];
                for (int v = 0; v < 4; ++v) {
                    ASSERT_GE(out.v[v], ch.first_vertex);
                    ASSERT_LT(out.v[v], ch.first_vertex + ch.vertex_count);
                    ASSERT_EQ(0, std::memcmp(&result.vertices[out.v[v]], &s.set.vertices[in.v[v]], sizeof(vertex)));
                }
            }
        }
        ++checked;
    }
    EXPECT_GT(checked, 5);
}

// Each far chunk's kept area, measured on the output faces, against its
// unpruned area (all of it is read: P = n). With a random order an element's
// rank is uniform, so E[s] = integral of s = 1 (the midpoint rule over
// x_i = (i + 0.5) / n is exact on s's linear pieces but for the two
// elements at its kinks) and the kept area sum(s_i a_i) has mean sum(a_i) and
// variance at most sum(a_i^2) Var(s), Var(s) = integral of s^2 - 1
// (sampling without replacement only lowers it). Allowed: 5 standard
// deviations, plus 1e-5 relative for float positions. With exact_area the
// kept area is the unpruned area to float precision.
TEST(Chunks, ExpectedAreaPerChunkPreserved) {
    strip_object s = make_strip(200000, 400, order_method::random);
    chunk_view view = strip_view();
    for (bool exact : {false, true}) {
        prune_params params;
        params.exact_area = exact;
        chunk_layout layout = form_chunks(s.info, s.prefix, view, params, {});
        chunked_result result = build_chunks(layout, s.prefix);
        int far = 0;
        for (size_t c = 0; c < result.chunks.size(); ++c) {
            const chunk& ch = result.chunks[c];
            if (ch.plan.region.u > 0.5) continue;
            ++far;
            double unpruned = 0, squares = 0;
            for (uint32_t rank : members_of(layout, layout.chunks[c])) {
                double a = s.set.elements[rank].area;
                unpruned += a;
                squares += a * a;
            }
            double kept = 0;
            for (uint64_t f = ch.first_face; f < ch.first_face + ch.face_count; ++f)
                kept += face_area(result.faces[f], result.vertices);
            double s2 = 0;  // integral of s^2, midpoint rule on a fine grid
            const int steps = 200000;
            for (int i = 0; i < steps; ++i) {
                double sx = area_scale(ch.plan.region, (i + 0.5) / steps);
                s2 += sx * sx / steps;
            }
            double bound = exact ? 1e-5 * unpruned : 5 * std::sqrt(squares * (s2 - 1)) + 1e-5 * unpruned;
            EXPECT_NEAR(kept, unpruned, bound) << "chunk " << c << ", u " << ch.plan.region.u
                                               << (exact ? ", exact area" : "");
            // And it is pruned: far fewer elements than it holds.
            EXPECT_LT(double(ch.kept), 0.8 * double(ch.elements));
        }
        EXPECT_GT(far, 3);
    }
}

// A whole object far away, scaled and moved by its transform, in several
// chunks that all see nearly one z: the result is make_plan at the object's
// centre plus prune_vertices, up to the difference of the plans. The chunks'
// distances are within the object's half diagonal e of its centre's d, so
// each chunk's kept count K_c is within n u beta e / d (+1 for rounding) of
// the object's K (beta = log_h 2), and the elements kept differ only in ranks
// between the smallest and largest K_c. A kept element's vertices differ by
// at most the largest |s_c(x) - s(x)| times its size, colours by the
// largest |alpha_c - alpha| times |c - c-bar|.
TEST(Chunks, FarObjectMatchesOnePlan) {
    strip_object s = make_strip(20000, 10, order_method::stratified);
    chunk_view view;
    view.camera = {0, 0, 1.5f};
    float scale = 2;
    view.transform = {scale, 0, 0, 0, 0, scale, 0, 1000, 0, 0, scale, 0};
    chunk_params chunking;
    chunking.max_spread = 0.006;  // the object's diagonal over its distance is about 0.02
    prune_params params;
    chunk_layout layout = form_chunks(s.info, s.prefix, view, params, chunking);
    ASSERT_GE(layout.chunks.size(), 3u);
    chunked_result result = build_chunks(layout, s.prefix);

    vec3f c = s.info.bounds.center();
    vec3f centre{scale * c.x, scale * c.y + 1000, scale * c.z};
    double d = length(centre - view.camera), e = scale * 0.5 * length(s.info.bounds.extent());
    double size = world_element_size(s.info, view);
    EXPECT_NEAR(size, scale * std::sqrt(s.set.types[0].total_area / 20000), 1e-9);
    double z = z_from_distance(d, view.fov_deg, view.height_px, size);
    prune_plan whole = make_plan(s.info.types, s.info.element_count, s.info.bounds, {.z = z}, params);
    ASSERT_LT(whole.region.u, 0.5);
    ASSERT_GT(whole.region.u, 0.1);
    std::vector<vertex> pruned(s.set.vertices.size());
    prune_vertices(whole, s.set.elements, s.set.vertices, {}, pruned, {});

    double beta = std::numbers::ln2 / std::log(params.h);
    double k_slack = double(s.info.element_count) * whole.region.u * beta * e / d * 1.01 + 1;
    uint64_t k_lo = whole.kept, k_hi = whole.kept;
    double ds = 0, dalpha = 0;
    for (const chunk& ch : result.chunks) {
        EXPECT_NEAR(double(ch.plan.kept), double(whole.kept), k_slack);
        k_lo = std::min(k_lo, ch.plan.kept);
        k_hi = std::max(k_hi, ch.plan.kept);
        for (int i = 0; i < 10000; ++i) {
            double x = (i + 0.5) / 10000;
            ds = std::max(ds, std::fabs(area_scale(ch.plan.region, x) - area_scale(whole.region, x)));
        }
        dalpha = std::max(dalpha, std::fabs(ch.plan.alpha - whole.alpha));
    }
    EXPECT_LE(std::llabs(int64_t(result.kept) - int64_t(whole.kept)), int64_t(k_hi - k_lo));

    uint64_t compared = 0;
    for (size_t ci = 0; ci < result.chunks.size(); ++ci) {
        const chunk& ch = result.chunks[ci];
        uint64_t at = ch.first_vertex;
        std::vector<uint32_t> ranks = members_of(layout, layout.chunks[ci]);
        for (uint64_t m = 0; m < ch.kept; at += s.set.elements[ranks[m]].vertex_count, ++m) {
            const element_record& el = s.set.elements[ranks[m]];
            if (ranks[m] >= whole.kept) continue;  // kept here, not by the one plan: counted above
            for (uint32_t v = 0; v < el.vertex_count; ++v) {
                const vertex& got = result.vertices[at + v];
                const vertex& want = pruned[el.first_vertex + v];
                const vertex& input = s.set.vertices[el.first_vertex + v];
                double reach = length(input.position - el.pivot);
                ASSERT_LE(length(got.position - want.position), ds * reach + 1e-5);
                vec3f off = input.color - whole.type_means[el.type];
                ASSERT_LE(length(got.color - want.color), dalpha * length(off) + 1e-6);
            }
            ++compared;
        }
    }
    EXPECT_GT(double(compared), 0.95 * double(whole.kept));
}

// The chunks cover the prefix, each rank once and in rank order within its
// chunk; each is within max_spread of its distance or small; max_chunks is
// obeyed; and the same input gives the same bytes.
TEST(Chunks, FormedDeterministicallyAndAsDocumented) {
    strip_object s = make_strip(50000, 200, order_method::stratified);
    chunk_view view = strip_view();
    chunk_params chunking;
    chunk_layout layout = form_chunks(s.info, s.prefix, view, {}, chunking);
    std::vector<bool> seen(s.info.element_count, false);
    uint64_t next = 0;
    for (const chunk& c : layout.chunks) {
        EXPECT_EQ(c.first_member, next);
        next += c.elements;
        std::vector<uint32_t> ranks = members_of(layout, c);
        EXPECT_TRUE(std::is_sorted(ranks.begin(), ranks.end()));
        for (uint32_t r : ranks) {
            ASSERT_FALSE(seen[r]) << "rank " << r << " in two chunks";
            seen[r] = true;
        }
        double diag = length(c.bounds.extent());
        EXPECT_TRUE(diag <= chunking.max_spread * c.distance || c.elements <= chunking.min_elements)
            << "a chunk of " << c.elements << " elements, diagonal " << diag << " at " << c.distance;
    }
    EXPECT_EQ(next, s.info.element_count);
    EXPECT_TRUE(std::all_of(seen.begin(), seen.end(), [](bool b) { return b; }));

    chunked_result a = prune_chunked(s.info, s.prefix, view, {}, chunking);
    chunked_result b = prune_chunked(s.info, s.prefix, view, {}, chunking);
    ASSERT_EQ(a.faces.size(), b.faces.size());
    ASSERT_EQ(a.vertices.size(), b.vertices.size());
    EXPECT_EQ(0, std::memcmp(a.faces.data(), b.faces.data(), a.faces.size() * sizeof(face)));
    EXPECT_EQ(0, std::memcmp(a.vertices.data(), b.vertices.data(), a.vertices.size() * sizeof(vertex)));
    ASSERT_EQ(a.chunks.size(), b.chunks.size());
    for (size_t c = 0; c < a.chunks.size(); ++c) EXPECT_EQ(a.chunks[c].kept, b.chunks[c].kept);

    // A cap: exactly that many chunks, the ones furthest over split first,
    // so the node around the camera's end (the most over) is split before
    // the far end is: the far end stays one chunk.
    chunking.max_chunks = 7;
    chunk_layout capped = form_chunks(s.info, s.prefix, view, {}, chunking);
    ASSERT_EQ(capped.chunks.size(), 7u);
    EXPECT_GE(capped.chunks.back().bounds.hi.y - capped.chunks.back().bounds.lo.y, 90);
}

// The cases that must not change anything: one element (kept as it is,
// near or far: a lone element is its whole object's first), and an empty
// object (no chunks, nothing kept).
TEST(Chunks, OneElementAndEmptyObject) {
    strip_object s = make_strip(1, 1, order_method::stratified);
    for (float y : {0.0f, 5000.0f}) {
        chunk_view view = strip_view();
        view.camera.y = -y;
        chunked_result r = prune_chunked(s.info, s.prefix, view, {}, {});
        ASSERT_EQ(r.chunks.size(), 1u);
        EXPECT_EQ(r.kept, 1u) << "at " << y;
        ASSERT_EQ(r.vertices.size(), 4u);
        if (r.chunks[0].plan.region.u >= 1)
            EXPECT_EQ(0, std::memcmp(r.vertices.data(), s.set.vertices.data(), 4 * sizeof(vertex)));
        else
            EXPECT_GT(r.chunks[0].plan.z, 10) << "far away it is pruned to u < 1 but still kept (rank 0)";
    }
    file_info empty;
    chunked_result none = prune_chunked(empty, {}, strip_view(), {}, {});
    EXPECT_EQ(none.chunks.size(), 0u);
    EXPECT_EQ(none.faces.size(), 0u);
    EXPECT_EQ(none.kept, 0u);
}

// Bad parameters and a short prefix: one clear line each.
TEST(Chunks, BadParametersThrow) {
    strip_object s = make_strip(2000, 50, order_method::stratified);
    chunk_view view = strip_view();
    auto expect = [&](const chunk_view& v, const prune_params& p, const chunk_params& c, const char* needle) {
        std::string what = error_message([&] { prune_chunked(s.info, s.prefix, v, p, c); });
        EXPECT_NE(what.find(needle), std::string::npos) << what;
        EXPECT_EQ(what.find('\n'), std::string::npos) << what;
    };
    expect(view, {}, {.max_spread = 0}, "max_spread");
    expect(view, {}, {.max_spread = NAN}, "max_spread");
    expect(view, {}, {.min_elements = 0}, "min_elements");
    expect(view, {}, {.max_chunks = 0}, "max_chunks");
    expect(view, {.h = 1}, {}, "h must be");
    chunk_view bad = view;
    bad.fov_deg = 180;
    expect(bad, {}, {}, "fov");
    bad = view;
    bad.height_px = 0;
    expect(bad, {}, {}, "height");
    bad = view;
    bad.camera.x = INFINITY;
    expect(bad, {}, {}, "camera");
    bad = view;
    bad.transform[5] = 0;  // y flattened
    expect(bad, {}, {}, "flatten");
    bad = view;
    bad.transform[3] = NAN;
    expect(bad, {}, {}, "transform");

    // Too short a prefix for the view: the near end needs all of it.
    element_prefix short_prefix = s.prefix;
    short_prefix.elements = short_prefix.elements.first(100);
    std::string what = error_message([&] { prune_chunked(s.info, short_prefix, view, {}, {}); });
    EXPECT_NE(what.find("needs 2000"), std::string::npos) << what;
}

// The grass field: one element a blade, rooted in the strip on z = 0.
TEST(Chunks, FieldBladesAreElements) {
    field_params params;
    params.blades = 3000;
    params.width = 4;
    params.length = 30;
    mesh m = generate_field(params);
    EXPECT_EQ(m.face_count(), 6000u);  // a quad and a triangle each
    element_set set = find_elements(m, {"grass", scale_mode::width, 0});
    EXPECT_EQ(set.elements.size(), 3000u);
    bounds3f b = set.bounds();
    EXPECT_EQ(b.lo.z, 0);
    // Roots in the strip; blades lean out by at most 0.4 of 1.3 blade heights.
    float lean = float(0.4 * 1.3 * params.blade_height);
    EXPECT_GE(b.lo.x, -2 - lean);
    EXPECT_LE(b.hi.x, 2 + lean);
    EXPECT_GE(b.lo.y, 0 - lean);
    EXPECT_LE(b.hi.y, 30 + lean);
    EXPECT_LE(b.hi.z, 1.3 * params.blade_height + 1e-6);
    for (const element_record& e : set.elements) ASSERT_NE(e.axis.z, 0) << "blades stand up";
    mesh again = generate_field(params);
    EXPECT_EQ(0, std::memcmp(m.positions.data(), again.positions.data(), m.positions.size() * sizeof(vec3f)));
    params.blades = 0;
    EXPECT_NE(error_message([&] { generate_field(params); }).find("blade"), std::string::npos);
    params.blades = 10;
    params.width = -1;
    EXPECT_NE(error_message([&] { generate_field(params); }).find("width"), std::string::npos);
}

TEST(Chunks, GenerateFieldCli) {
    temp_dir dir("generate-field");
    std::string file = dir / "field.sprune";
    run_result r = run_sprune("generate field --blades 5000 --width 4 --length 40 --seed 3 -o " + file, dir);
    ASSERT_EQ(r.code, 0) << r.err;
    run_result info = run_sprune("info --json --verify " + file, dir);
    ASSERT_EQ(info.code, 0) << info.err;
    auto j = nlohmann::json::parse(info.out);
    EXPECT_EQ(j["elements"], 5000);
    EXPECT_EQ(j["faces"], 10000);
    EXPECT_EQ(j["vertices"], 25000);
    EXPECT_EQ(j["checksums_ok"], true);
    EXPECT_EQ(j["types"][0]["name"], "grass");
    EXPECT_EQ(j["types"][0]["scale_mode"], "width");
    EXPECT_EQ(j["bounds"][0][2], 0.0);
    EXPECT_GT(j["bounds"][1][1].get<double>(), 39);

    for (const char* args : {"--blades 0", "--width 0", "--length -5"}) {
        run_result bad = run_sprune(std::string("generate field ") + args + " -o " + dir / "bad.sprune", dir);
        EXPECT_EQ(bad.code, 1) << args << ": " << bad.err;
        EXPECT_EQ(bad.err.rfind("sprune: error: ", 0), 0u) << bad.err;
        EXPECT_EQ(std::count(bad.err.begin(), bad.err.end(), '\n'), 1) << bad.err;
        EXPECT_FALSE(std::filesystem::exists(dir / "bad.sprune"));
    }
}
