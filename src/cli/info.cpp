// sprune info: what a .sprune file holds; with --verify, whether every
// checksum holds. Opening the file checks the header, the tables and the
// calibration section, the bytes info reads; --verify reads every chunk.
#include <cstdio>

#include "commands.h"
#include "sprune/file.h"

namespace sprune::cli {

namespace {
nlohmann::json vec_json(vec3f v) { return {v.x, v.y, v.z}; }
}  // namespace

void add_info(CLI::App& command) {
    CLI::App* c = &command;
    auto input = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    auto verify = std::make_shared<bool>(false);
    c->add_option("input", *input, ".sprune file")->required();
    c->add_flag("--json", *json, "print as JSON");
    c->add_flag("--verify", *verify, "also read every chunk and verify its checksum (exit 1 if one fails)");
    c->callback([=] {
        sprune_reader file(*input);
        const bool ok = !*verify || file.verify_all();
        const file_info& f = file.info();
        nlohmann::json types = nlohmann::json::array();
        for (const element_type& t : f.types)
            types.push_back({{"name", t.name},
                             {"count", t.count},
                             {"scale_mode", to_string(t.mode)},
                             {"mean_color", vec_json(t.mean_color)},
                             {"mean_area", t.mean_area},
                             {"total_area", t.total_area}});
        nlohmann::json j = {{"file", *input},
                            {"version", f.version},
                            {"elements", f.element_count},
                            {"faces", f.face_count},
                            {"vertices", f.vertex_count},
                            {"has_normals", f.has_normals},
                            {"types", types},
                            {"bounds", {vec_json(f.bounds.lo), vec_json(f.bounds.hi)}},
                            {"order", to_string(f.order)},
                            {"seed", f.seed},
                            {"chunk_bytes", f.chunk_bytes},
                            {"chunks", file.chunk_total()},
                            {"file_bytes", f.file_bytes},
                            {"calibration_bytes", f.calibration_bytes},
                            {"chunks_verified", file.chunks_verified()}};
        if (*verify) j["checksums_ok"] = ok;
        if (const calibration_table* t = file.calibration())
            j["calibration"] = {{"levels", t->level_count()},
                                {"smallest_u", t->levels.back()},
                                {"directions", t->direction_count()},
                                {"footprints", t->footprint_count()}};
        if (*json) {
            std::printf("%s\n", j.dump(2).c_str());
        } else {
            std::printf("%s: sprune format %u, %llu bytes\n", input->c_str(), f.version,
                        (unsigned long long)f.file_bytes);
            std::printf("  elements %llu, faces %llu, vertices %llu%s\n",
                        (unsigned long long)f.element_count, (unsigned long long)f.face_count,
                        (unsigned long long)f.vertex_count, f.has_normals ? ", with normals" : "");
            std::printf("  order %s, seed %llu\n", to_string(f.order), (unsigned long long)f.seed);
            std::printf("  bounds (%g %g %g) - (%g %g %g)\n", f.bounds.lo.x, f.bounds.lo.y,
                        f.bounds.lo.z, f.bounds.hi.x, f.bounds.hi.y, f.bounds.hi.z);
            for (const element_type& t : f.types)
                std::printf("  type %-10s %llu elements, %s scaling, mean colour (%.4f %.4f %.4f), "
                            "mean area %.6g\n",
                            t.name.c_str(), (unsigned long long)t.count, to_string(t.mode),
                            t.mean_color.x, t.mean_color.y, t.mean_color.z, t.mean_area);
            if (const calibration_table* t = file.calibration())
                std::printf("  calibration: %zu levels down to u = %.4g, %zu directions, %zu footprints (%llu bytes)\n",
                            t->level_count(), double(t->levels.back()), t->direction_count(), t->footprint_count(),
                            (unsigned long long)f.calibration_bytes);
            else
                std::printf("  calibration: none (renders run pre-passes or use the formula's corrections)\n");
            if (*verify)
                std::printf("  checksums: %s (%llu chunks)\n", ok ? "all good" : "DAMAGED",
                            (unsigned long long)file.chunk_total());
            else
                std::printf("  checksums: header, tables%s good; %llu chunks not read (--verify checks them)\n",
                            file.calibration() ? " and calibration" : "", (unsigned long long)file.chunk_total());
        }
        if (!ok) throw error(*input + ": checksum mismatch (file damaged)");
    });
}

}  // namespace sprune::cli
