// sprune compare: the image metrics of a test render against a reference.
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "commands.h"
#include "sprune/render/image.h"
#include "sprune/render/metrics.h"

namespace sprune::cli {

// The error contract is one line: OpenImageIO's messages may span several.
image read_image_one_line(const std::string& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) throw error(path + ": no such file");
    try {
        return read_image(path);
    } catch (const error& e) {
        throw error(one_line(e.what()));
    }
}

namespace {

// Non-finite numbers have no JSON form: null (psnr is +inf exactly when rmse is 0).
nlohmann::json number(double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
}

// Why a metric came out undefined, for the text output.
std::string why_mean(const image_metrics& m) {
    return std::isnan(m.ref_mean_y) ? "n/a (not a number in the images)"
                                    : "n/a (reference mean luminance is not positive)";
}
std::string why_spread(uint64_t pixels, double ref_std, const char* region) {
    if (pixels == 0) return std::string("n/a (") + region + " is empty)";
    if (ref_std == 0)
        return std::string("n/a (reference luminance has no spread over the ") + region + ")";
    return "n/a (not a number in the images)";
}

void print_line(const char* key, double v, const std::string& undefined) {
    if (std::isnan(v))
        std::printf("%-22s %s\n", key, undefined.c_str());
    else
        std::printf("%-22s %.6g\n", key, v);
}

}  // namespace

void add_compare(CLI::App& command) {
    CLI::App* c = &command;
    auto ref_path = std::make_shared<std::string>();
    auto test_path = std::make_shared<std::string>();
    auto json = std::make_shared<bool>(false);
    c->add_option("reference", *ref_path,
                  "reference image (the unpruned render; its alpha gives the mask)")
        ->required();
    c->add_option("test", *test_path, "test image, same size")->required();
    c->add_flag("--json", *json, "print as JSON");
    c->callback([=] {
        image ref = read_image_one_line(*ref_path);
        image test = read_image_one_line(*test_path);
        image_metrics m = compare_images(ref, test);
        if (*json) {
            nlohmann::json j = {{"reference", *ref_path},
                                {"test", *test_path},
                                {"width", m.width},
                                {"height", m.height},
                                {"mean_rel_error", number(m.mean_rel_error)},
                                {"contrast_ratio", number(m.contrast_ratio)},
                                {"detail_contrast_ratio", number(m.detail_contrast_ratio)},
                                {"rmse", number(m.rmse)},
                                {"psnr", number(m.psnr)},
                                {"ssim", number(m.ssim)},
                                {"mask_pixels", m.mask_pixels},
                                {"detail_mask_pixels", m.detail_mask_pixels},
                                {"ref_mean_y", number(m.ref_mean_y)},
                                {"test_mean_y", number(m.test_mean_y)},
                                {"ref_std_y", number(m.ref_std_y)},
                                {"test_std_y", number(m.test_std_y)},
                                {"ref_detail_std", number(m.ref_detail_std)},
                                {"test_detail_std", number(m.test_detail_std)},
                                {"peak_y", number(m.peak_y)}};
            std::printf("%s\n", j.dump(2).c_str());
            return;
        }
        std::printf("%-22s %s\n", "reference", ref_path->c_str());
        std::printf("%-22s %s\n", "test", test_path->c_str());
        std::printf("%-22s %dx%d\n", "size", m.width, m.height);
        print_line("mean_rel_error", m.mean_rel_error, why_mean(m));
        print_line("contrast_ratio", m.contrast_ratio,
                   why_spread(m.mask_pixels, m.ref_std_y, "mask"));
        print_line("detail_contrast_ratio", m.detail_contrast_ratio,
                   why_spread(m.detail_mask_pixels, m.ref_detail_std, "eroded mask"));
        print_line("rmse", m.rmse, "n/a (not a number in the images)");
        if (std::isinf(m.psnr))
            std::printf("%-22s inf (identical luminance)\n", "psnr");
        else
            print_line("psnr", m.psnr,
                       !(m.peak_y > 0) ? "n/a (reference peak luminance is not positive)"
                                       : "n/a (not a number in the images)");
        print_line("ssim", m.ssim,
                   m.width < 11 || m.height < 11 ? "n/a (image smaller than the 11x11 window)"
                   : !(m.peak_y > 0)             ? "n/a (reference peak luminance is not positive)"
                                                 : "n/a (not a number in the images)");
        std::printf("%-22s %llu\n", "mask_pixels", (unsigned long long)m.mask_pixels);
        std::printf("%-22s %llu\n", "detail_mask_pixels", (unsigned long long)m.detail_mask_pixels);
        print_line("ref_mean_y", m.ref_mean_y, "n/a");
        print_line("test_mean_y", m.test_mean_y, "n/a");
        print_line("ref_std_y", m.ref_std_y, "n/a (mask is empty)");
        print_line("test_std_y", m.test_std_y, "n/a (mask is empty)");
        print_line("ref_detail_std", m.ref_detail_std, "n/a (eroded mask is empty)");
        print_line("test_detail_std", m.test_detail_std, "n/a (eroded mask is empty)");
        print_line("peak_y", m.peak_y, "n/a");
    });
}

}  // namespace sprune::cli
