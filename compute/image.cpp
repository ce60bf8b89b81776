#include "image.h"

#include <algorithm>
#include <cmath>
#include <memory>
#include <unistd.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "error.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

// Reads through an opened ImageInput and converts to RGB float, checking every value.
Image read_opened(OIIO::ImageInput& in, const std::string& name, const ReadImageOptions& options) {
    const OIIO::ImageSpec& spec = in.spec();
    require(spec.width > 0 && spec.height > 0 && spec.nchannels > 0, name, ": image has no pixels");
    require(spec.depth <= 1, name, ": volume images are not supported");
    const auto w = static_cast<uint32_t>(spec.width), h = static_cast<uint32_t>(spec.height);
    const auto nc = static_cast<uint32_t>(spec.nchannels);
    std::vector<float> raw(std::size_t{w} * h * nc);
    if (!in.read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, raw.data())) {
        std::string message = in.geterror();
        fail(name, ": cannot decode image (", message.empty() ? "truncated or corrupt" : message, ")");
    }
    // OIIO may report a problem (e.g. a truncated PNG) only through its error state.
    if (in.has_error()) fail(name, ": cannot decode image (", in.geterror(), ")");

    const bool integer = spec.format.basetype != OIIO::TypeDesc::HALF &&
                         spec.format.basetype != OIIO::TypeDesc::FLOAT &&
                         spec.format.basetype != OIIO::TypeDesc::DOUBLE;
    const bool srgb = integer && options.decode == Decode::srgb;
    // Gray + alpha has 2 channels: the first is the gray value.
    const uint32_t colour_channels = nc >= 3 ? 3 : 1;
    Image out(w, h, 3);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x)
            for (uint32_t c = 0; c < 3; ++c) {
                const uint32_t source_channel = colour_channels == 3 ? c : 0;
                float v = raw[(std::size_t{y} * w + x) * nc + source_channel];
                if (!std::isfinite(v))
                    fail(name, ": pixel (", x, ", ", y, ") channel ", source_channel, " is ",
                         std::isnan(v) ? "NaN" : "infinite");
                if (srgb) v = static_cast<float>(srgb_to_linear(v));
                out.at(x, y, c) = v;
            }
    return out;
}

}  // namespace

double srgb_to_linear(double s) {
    return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

Image read_image_rgb(const fs::path& file, const ReadImageOptions& options) {
    const std::string name = file.string();
    std::error_code ec;
    require(fs::is_regular_file(file, ec), name, ": no such file");
    auto in = OIIO::ImageInput::open(name);
    if (!in) fail(name, ": cannot open image (", OIIO::geterror(), ")");
    Image image = read_opened(*in, name, options);
    in->close();
    return image;
}

Image read_image_rgb(std::span<const std::byte> encoded, const std::string& name, const ReadImageOptions& options) {
    // Formats whose reader takes an in-memory proxy are decoded in place; the others go through a
    // temporary file that is removed again.
    OIIO::Filesystem::IOMemReader proxy(encoded.data(), encoded.size());
    OIIO::ImageSpec config;
    config.attribute("oiio:ioproxy", OIIO::TypeDesc::PTR, &proxy);
    auto in = OIIO::ImageInput::create(name, false, &config);
    if (in && in->supports("ioproxy")) {
        in->set_ioproxy(&proxy);
        if (!in->open(name, const_cast<OIIO::ImageSpec&>(in->spec()), config))
            fail(name, ": cannot open image (", in->geterror(), ")");
        Image image = read_opened(*in, name, options);
        in->close();
        return image;
    }
    const fs::path ext = fs::path(name).extension();
    const fs::path temp = fs::temp_directory_path() / cat("btf-member-", getpid(), "-", &proxy, ext.string());
    {
        std::FILE* f = std::fopen(temp.c_str(), "wb");
        require(f != nullptr, temp.string(), ": cannot create a temporary file");
        const bool ok = std::fwrite(encoded.data(), 1, encoded.size(), f) == encoded.size();
        std::fclose(f);
        require(ok, temp.string(), ": cannot write a temporary file");
    }
    try {
        auto file_in = OIIO::ImageInput::open(temp.string());
        if (!file_in) fail(name, ": cannot open image (", OIIO::geterror(), ")");
        Image image = read_opened(*file_in, name, options);
        file_in->close();
        fs::remove(temp);
        return image;
    } catch (...) {
        std::error_code ec;
        fs::remove(temp, ec);
        throw;
    }
}

void write_image(const fs::path& file, const Image& image, PixelFormat format) {
    require(image.width > 0 && image.height > 0 && image.channels > 0, file.string(), ": cannot write an empty image");
    require(image.pixels.size() == image.texel_count() * image.channels, file.string(), ": image buffer size mismatch");
    OIIO::TypeDesc type = OIIO::TypeDesc::UINT8;
    switch (format) {
        case PixelFormat::uint8: type = OIIO::TypeDesc::UINT8; break;
        case PixelFormat::uint16: type = OIIO::TypeDesc::UINT16; break;
        case PixelFormat::half: type = OIIO::TypeDesc::HALF; break;
        case PixelFormat::float32: type = OIIO::TypeDesc::FLOAT; break;
    }
    // The temporary keeps the real extension: OIIO picks the format from it.
    const fs::path temp = file.parent_path() / cat(".", file.stem().string(), ".partial-", getpid(), file.extension().string());
    OIIO::ImageSpec spec(static_cast<int>(image.width), static_cast<int>(image.height),
                         static_cast<int>(image.channels), type);
    auto out = OIIO::ImageOutput::create(file.string());
    if (!out) fail(file.string(), ": no image writer for this file type (", OIIO::geterror(), ")");
    if (!out->open(temp.string(), spec)) fail(file.string(), ": cannot create (", out->geterror(), ")");
    const bool integer = format == PixelFormat::uint8 || format == PixelFormat::uint16;
    std::vector<float> clamped;
    const float* data = image.pixels.data();
    if (integer) {
        clamped.resize(image.pixels.size());
        for (std::size_t i = 0; i < clamped.size(); ++i) clamped[i] = std::clamp(image.pixels[i], 0.0f, 1.0f);
        data = clamped.data();
    }
    const bool ok = out->write_image(OIIO::TypeDesc::FLOAT, data) && out->close();
    if (!ok) {
        std::error_code ec;
        fs::remove(temp, ec);
        fail(file.string(), ": cannot write (", out->geterror(), ")");
    }
    fs::rename(temp, file);
}

}  // namespace btf
