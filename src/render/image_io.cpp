// Image files through OpenImageIO: EXR linear float, PNG 8-bit sRGB.
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>

#include "sprune/render/image.h"
#include "sprune/text_file.h"

namespace sprune {

namespace {
std::string lower_extension(const std::string& path) {
    std::string ext = std::filesystem::path(path).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return ext;
}
}  // namespace

// The name of the EXR channel that keeps an opaque image's coverage.
constexpr const char* coverage_channel = "coverage";

void write_image(const std::string& path, const image& img) {
    std::string ext = lower_extension(path);
    bool exr = ext == ".exr";
    if (!exr && ext != ".png") throw error(path + ": unsupported image format '" + ext + "' (expected .exr or .png)");
    if (img.width <= 0 || img.height <= 0) throw error(path + ": empty image");
    // Encoded in memory, then written through output_file, which checks
    // every write: OpenImageIO's PNG writer ignores its stdio errors, so a
    // full disk would leave a truncated picture reported as written.
    std::vector<unsigned char> encoded;
    OIIO::Filesystem::IOVecOutput proxy(encoded);
    auto out = OIIO::ImageOutput::create(path);
    if (!out) throw error(path + ": cannot create image writer: " + OIIO::geterror());
    if (!out->supports("ioproxy")) throw error(path + ": this OpenImageIO cannot encode " + ext + " in memory");
    // An opaque PNG drops alpha; an opaque EXR keeps the coverage, not as alpha.
    const int channels = img.opaque && !exr ? 3 : 4;
    OIIO::ImageSpec spec(img.width, img.height, channels, exr ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    if (img.opaque) {
        spec.alpha_channel = -1;
        if (exr) spec.channelnames = {"R", "G", "B", coverage_channel};
    } else {
        spec.alpha_channel = 3;
        // The PNG bytes below are unassociated already: OpenImageIO must not
        // divide them by alpha again (it would, in sRGB, without this).
        if (!exr) spec.attribute("oiio:UnassociatedAlpha", 1);
    }
    if (exr) spec.attribute("compression", "zip");
    void* proxy_ptr = &proxy;
    spec.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy_ptr);
    bool ok = out->open(path, spec);
    if (ok) {
        if (exr) {
            ok = out->write_image(OIIO::TypeDesc::FLOAT, img.rgba.data());
        } else {
            const size_t pixels = size_t(img.width) * size_t(img.height);
            std::vector<uint8_t> bytes(pixels * size_t(channels));
            for (size_t p = 0; p < pixels; ++p) {
                const float* from = &img.rgba[4 * p];
                uint8_t* to = &bytes[p * size_t(channels)];
                // Unassociated by the alpha as stored, so that a decoder's
                // colour times its alpha gives back the associated colour.
                float scale = 1;
                if (!img.opaque) {
                    to[3] = uint8_t(std::lround(std::clamp(from[3], 0.0f, 1.0f) * 255));
                    scale = to[3] > 0 ? 255.0f / float(to[3]) : 0.0f;
                }
                for (int c = 0; c < 3; ++c) to[c] = linear_to_srgb8(from[c] * scale);
            }
            ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
        }
        ok = out->close() && ok;
    }
    if (!ok) throw error(path + ": cannot write image: " + out->geterror());
    if (encoded.empty()) throw error(path + ": cannot write image: the encoder produced nothing");
    // The temporary keeps the extension, as every image writer's does.
    output_file file(path, ext);
    file.write_at(encoded.data(), encoded.size(), 0);
    file.commit();
}

bool is_complete_png(const std::string& bytes) {
    static const char signature[] = "\x89PNG\r\n\x1a\n";
    if (bytes.size() < 8 || bytes.compare(0, 8, signature, 8) != 0) return false;
    size_t at = 8;
    while (bytes.size() - at >= 12) {
        const auto byte = [&](size_t i) { return uint32_t(uint8_t(bytes[at + i])); };
        const uint64_t length = (byte(0) << 24) | (byte(1) << 16) | (byte(2) << 8) | byte(3);
        if (length > bytes.size() - at - 12) return false;
        const bool end = bytes.compare(at + 4, 4, "IEND") == 0;
        at += 12 + size_t(length);
        if (end) return at == bytes.size();
    }
    return false;
}

image read_image(const std::string& path) {
    check_regular_file(path);  // OpenImageIO would block on a FIFO
    // Unassociated alpha (PNG's) is kept as stored, to be decoded from sRGB
    // before it multiplies: OpenImageIO would multiply the sRGB values.
    OIIO::ImageSpec config;
    config.attribute("oiio:UnassociatedAlpha", 1);
    auto in = OIIO::ImageInput::open(path, &config);
    if (!in) throw error(path + ": cannot read image: " + OIIO::geterror());
    const OIIO::ImageSpec& spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || spec.nchannels < 1 || spec.width > 1 << 16 ||
        spec.height > 1 << 16)
        throw error(path + ": unsupported image size");
    int channels = spec.nchannels;
    bool eight_bit = spec.format == OIIO::TypeDesc::UINT8;
    std::vector<float> data(size_t(spec.width) * spec.height * channels);
    if (!in->read_image(0, 0, 0, channels, OIIO::TypeDesc::FLOAT, data.data()))
        throw error(path + ": cannot read image: " + in->geterror());
    image img(spec.width, spec.height);
    int alpha = spec.alpha_channel >= 0 ? spec.alpha_channel : (channels == 4 ? 3 : -1);
    const int coverage = spec.channelindex(coverage_channel);
    if (coverage >= 0 && spec.alpha_channel < 0) alpha = coverage;
    img.opaque = alpha < 0 || alpha == coverage;
    const bool unassociated = !img.opaque && spec.get_int_attribute("oiio:UnassociatedAlpha", 0) != 0;
    for (size_t p = 0; p < size_t(spec.width) * spec.height; ++p) {
        const float* src = &data[p * channels];
        float* dst = &img.rgba[4 * p];
        dst[3] = alpha >= 0 ? src[alpha] : 1.0f;
        for (int c = 0; c < 3; ++c) {
            float v = src[channels >= 3 ? c : 0];
            dst[c] = eight_bit ? srgb_to_linear(v) : v;
            if (unassociated) dst[c] *= dst[3];
        }
    }
    return img;
}

}  // namespace sprune
