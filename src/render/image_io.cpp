// Image files through OpenImageIO: EXR linear float, PNG 8-bit sRGB.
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

void write_image(const std::string& path, const image& img) {
    std::string ext = lower_extension(path);
    bool exr = ext == ".exr";
    if (!exr && ext != ".png") throw error(path + ": unsupported image format '" + ext + "' (expected .exr or .png)");
    if (img.width <= 0 || img.height <= 0) throw error(path + ": empty image");
    // The temporary keeps the extension: OpenImageIO picks the format by it.
    output_file file(path, ext);
    const std::string& tmp = file.temp_path();
    auto out = OIIO::ImageOutput::create(tmp);
    if (!out) throw error(path + ": cannot create image writer: " + OIIO::geterror());
    OIIO::ImageSpec spec(img.width, img.height, 4, exr ? OIIO::TypeDesc::FLOAT : OIIO::TypeDesc::UINT8);
    spec.alpha_channel = 3;
    if (exr) spec.attribute("compression", "zip");
    bool ok = out->open(tmp, spec);
    if (ok) {
        if (exr) {
            ok = out->write_image(OIIO::TypeDesc::FLOAT, img.rgba.data());
        } else {
            std::vector<uint8_t> bytes(img.rgba.size());
            for (size_t i = 0; i < img.rgba.size(); ++i) {
                float v = img.rgba[i];
                bytes[i] = (i % 4 == 3) ? uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255))
                                        : linear_to_srgb8(v);
            }
            ok = out->write_image(OIIO::TypeDesc::UINT8, bytes.data());
        }
        ok = out->close() && ok;
    }
    if (!ok) throw error(path + ": cannot write image: " + out->geterror());
    file.commit();
}

image read_image(const std::string& path) {
    auto in = OIIO::ImageInput::open(path);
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
    for (size_t p = 0; p < size_t(spec.width) * spec.height; ++p) {
        const float* src = &data[p * channels];
        float* dst = &img.rgba[4 * p];
        for (int c = 0; c < 3; ++c) {
            float v = src[channels >= 3 ? c : 0];
            dst[c] = eight_bit ? srgb_to_linear(v) : v;
        }
        dst[3] = alpha >= 0 ? src[alpha] : 1.0f;
    }
    return img;
}

}  // namespace sprune
