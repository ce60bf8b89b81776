#include "image/image.h"

#include <algorithm>
#include <array>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <limits>
#include <memory>
#include <unistd.h>

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include "base/durable_file.h"
#include "base/error.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

// Where a file says its colours are CIE XYZ: its first three channels named X, Y, Z (the indices of
// those channels, in that order), or OpenEXR chromaticities of the XYZ primaries.
struct XyzChannels {
    bool xyz = false;
    std::array<int, 3> channels{0, 1, 2};
};

XyzChannels xyz_channels(const OIIO::ImageSpec& spec) {
    XyzChannels found;
    std::array<int, 3> named{-1, -1, -1};
    for (int c = 0; c < spec.nchannels; ++c)
        for (int k = 0; k < 3; ++k)
            if (spec.channel_name(c) == std::string(1, "XYZ"[k])) named[std::size_t(k)] = c;
    if (named[0] >= 0 && named[1] >= 0 && named[2] >= 0) return {true, named};
    if (const OIIO::ParamValue* p = spec.find_attribute("chromaticities", OIIO::TypeDesc(OIIO::TypeDesc::FLOAT, 8))) {
        const float* c = static_cast<const float*>(p->data());
        constexpr float xyz_primaries[8] = {1, 0, 0, 1, 0, 0, 1.0f / 3, 1.0f / 3};
        bool same = true;
        for (int i = 0; i < 8; ++i) same = same && std::abs(c[i] - xyz_primaries[i]) < 1e-3f;
        found.xyz = same;
    }
    return found;
}

// The file's EXIF orientation (1 to 8; 1 where it says none, or nonsense): how its stored rows and
// columns are laid out on the displayed image. Radiance .hdr files say theirs in the resolution line
// ("+X 800 -Y 800": columns stored left to right, each top to bottom), which OpenImageIO reports so.
int orientation_of(const OIIO::ImageSpec& spec) {
    const int o = spec.get_int_attribute("Orientation", 1);
    return o >= 1 && o <= 8 ? o : 1;
}

// The displayed image's size: the stored one, its sides exchanged where rows become columns.
std::pair<uint32_t, uint32_t> displayed_size(const OIIO::ImageSpec& spec) {
    const auto w = static_cast<uint32_t>(spec.width), h = static_cast<uint32_t>(spec.height);
    return orientation_of(spec) >= 5 ? std::pair{h, w} : std::pair{w, h};
}

// Where displayed pixel (x, y) of a w x h display is stored, by the EXIF definitions (stored row 0
// is the displayed top (1-2), bottom (3-4), left (5, 8) or right (6-7) edge). Hand-written: Debian
// 12's OpenImageIO 2.4 ImageBufAlgo::reorient turns 5 and 7 the wrong way (OpenImageIO issue 4661,
// fixed in 2026 by pull request 5350).
std::pair<uint32_t, uint32_t> stored_position(int orientation, uint32_t x, uint32_t y, uint32_t w, uint32_t h) {
    switch (orientation) {
    case 2: return {w - 1 - x, y};
    case 3: return {w - 1 - x, h - 1 - y};
    case 4: return {x, h - 1 - y};
    case 5: return {y, x};
    case 6: return {y, w - 1 - x};
    case 7: return {h - 1 - y, w - 1 - x};
    case 8: return {h - 1 - y, x};
    default: return {x, y};
    }
}

// Reads through an opened ImageInput whose header check_header has passed and converts to RGB
// float as displayed (the file's orientation applied), checking every value.
Image read_opened(OIIO::ImageInput& in, const std::string& name, const ReadImageOptions& options) {
    const OIIO::ImageSpec& spec = in.spec();
    require(spec.depth <= 1, name, ": volume images are not supported");
    const auto stored_w = static_cast<uint32_t>(spec.width);
    const auto [w, h] = displayed_size(spec);
    const int orientation = orientation_of(spec);
    const auto nc = static_cast<uint32_t>(spec.nchannels);
    std::vector<float> raw(std::size_t{w} * h * nc);
    // OpenImageIO's progress callback returns true to stop the read.
    struct Poll {
        const std::function<bool()>& cancelled;
        bool stopped = false;
    } poll{options.cancelled};
    const OIIO::ProgressCallback progress = [](void* opaque, float) {
        auto& p = *static_cast<Poll*>(opaque);
        return p.stopped = p.stopped || p.cancelled();
    };
    const bool read = in.read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, raw.data(), OIIO::AutoStride, OIIO::AutoStride,
                                    OIIO::AutoStride, options.cancelled ? progress : nullptr, &poll);
    if (poll.stopped) throw Cancelled();  // OpenImageIO 2.4 stops there but reports success
    if (!read) {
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
    const XyzChannels said = xyz_channels(spec);
    const bool xyz = options.colours == Colours::xyz || (options.colours == Colours::automatic && said.xyz);
    require(!xyz || colour_channels == 3, name, ": read as CIE XYZ but has ", nc, " channel", nc == 1 ? "" : "s");
    const std::array<int, 3> source = said.xyz ? said.channels : std::array<int, 3>{0, 1, 2};
    Image out(w, h, 3);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const auto [sx, sy] = stored_position(orientation, x, y, w, h);
            std::array<double, 3> value{};
            for (uint32_t c = 0; c < 3; ++c) {
                const auto source_channel = colour_channels == 3 ? uint32_t(source[c]) : 0u;
                float v = raw[(std::size_t{sy} * stored_w + sx) * nc + source_channel];
                if (!std::isfinite(v))
                    fail(name, ": pixel (", x, ", ", y, ") channel ", source_channel, " is ",
                         std::isnan(v) ? "NaN" : "infinite");
                if (srgb) v = static_cast<float>(srgb_to_linear(v));
                value[c] = v;
            }
            if (xyz) value = xyz_to_linear_srgb(value);
            for (uint32_t c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(value[c]);
        }
    return out;
}

}  // namespace

double srgb_to_linear(double s) {
    return s <= 0.04045 ? s / 12.92 : std::pow((s + 0.055) / 1.055, 2.4);
}

std::array<double, 3> xyz_to_linear_srgb(const std::array<double, 3>& v) {
    // IEC 61966-2-1 (sRGB), the inverse of its RGB-to-XYZ matrix for the Rec. 709 primaries and D65.
    constexpr double m[3][3] = {{3.2406, -1.5372, -0.4986}, {-0.9689, 1.8758, 0.0415}, {0.0557, -0.2040, 1.0570}};
    std::array<double, 3> out{};
    for (std::size_t r = 0; r < 3; ++r) out[r] = m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2];
    return out;
}

std::string_view colours_name(Colours colours) {
    switch (colours) {
    case Colours::automatic: return "auto";
    case Colours::rgb: return "rgb";
    case Colours::xyz: return "xyz";
    }
    return "auto";
}

std::optional<Colours> parse_colours(std::string_view name) {
    for (Colours c : {Colours::automatic, Colours::rgb, Colours::xyz})
        if (colours_name(c) == name) return c;
    return std::nullopt;
}

namespace {

// The reader of the format `name`'s extension names, not opened: OIIO's create() given a whole file
// name would open it and, failing, try every reader it knows (seconds per bad image, and a decoder
// chosen by what the bytes look like rather than by what the dataset says).
std::unique_ptr<OIIO::ImageInput> reader_for(const std::string& name) {
    std::string extension = fs::path(name).extension().string();
    if (!extension.empty()) extension.erase(0, 1);
    require(!extension.empty(), name, ": no file extension to tell the image format by");
    auto in = OIIO::ImageInput::create(extension);
    if (!in) fail(name, ": '.", extension, "' is not an image format this build reads (", OIIO::geterror(), ")");
    return in;
}

// The header's checks, before any pixel is decoded.
void check_header(const OIIO::ImageSpec& spec, const std::string& name, const ReadImageOptions& options) {
    require(spec.width > 0 && spec.height > 0 && spec.nchannels > 0, name, ": image has no pixels");
    const uint64_t pixels = uint64_t(spec.width) * uint64_t(spec.height);
    require(pixels <= options.max_pixels, name, ": image header says ", spec.width, "x", spec.height, " (", pixels,
            " pixels), over the limit of ", options.max_pixels, " pixels");
    const auto [w, h] = displayed_size(spec);
    if (options.expected_width > 0)
        require(w == options.expected_width && h == options.expected_height, name, ": image is ", w, "x", h,
                " but the dataset's images are ", options.expected_width, "x", options.expected_height);
}

}  // namespace

int unnamed_temporary_file(const fs::path& dir) {
    int fd = ::open(dir.c_str(), O_TMPFILE | O_RDWR | O_CLOEXEC, 0600);
    if (fd < 0) {  // a filesystem without O_TMPFILE: a private file (mkostemp: 0600, O_EXCL), unlinked at once
        std::string pattern = (dir / "btf-member-XXXXXX").string();
        fd = ::mkostemp(pattern.data(), O_CLOEXEC);
        if (fd >= 0) ::unlink(pattern.c_str());
    }
    return fd;
}

namespace {

// An open reader of `name`'s format over `path`, or over the in-memory `encoded` bytes (`path` empty).
// File-only readers get the bytes through an unnamed file in the temporary folder, returned in `fd`
// (the caller closes it after reading) and opened by its /proc/self/fd name.
std::unique_ptr<OIIO::ImageInput> open_reader(const std::string& name, const fs::path& path, std::span<const std::byte> encoded,
                                              OIIO::Filesystem::IOMemReader* proxy, int& fd) {
    auto in = reader_for(name);
    OIIO::ImageSpec spec;
    if (path.empty() && in->supports("ioproxy")) {
        in->set_ioproxy(proxy);
        if (!in->open(name, spec)) fail(name, ": not a readable '", in->format_name(), "' image (", in->geterror(), ")");
        return in;
    }
    fs::path target = path;
    if (path.empty()) {
        const fs::path dir = fs::temp_directory_path();
        fd = unnamed_temporary_file(dir);
        require(fd >= 0, dir.string(), ": cannot create a temporary file for ", name, " (", std::strerror(errno), ")");
        for (std::size_t at = 0; at < encoded.size();) {
            const ssize_t n = ::write(fd, encoded.data() + at, encoded.size() - at);
            require(n > 0, dir.string(), ": cannot write a temporary file for ", name, " (", std::strerror(errno), ")");
            at += std::size_t(n);
        }
        target = cat("/proc/self/fd/", fd);
    }
    if (!in->open(target.string(), spec)) fail(name, ": not a readable '", in->format_name(), "' image (", in->geterror(), ")");
    return in;
}

struct ClosesFd {
    int fd = -1;
    ~ClosesFd() {
        if (fd >= 0) ::close(fd);
    }
};

Image read_with(const std::string& name, const fs::path& path, std::span<const std::byte> encoded, const ReadImageOptions& options) {
    OIIO::Filesystem::IOMemReader proxy(encoded.data(), encoded.size());
    ClosesFd temp;
    auto in = open_reader(name, path, encoded, &proxy, temp.fd);
    check_header(in->spec(), name, options);
    Image image = read_opened(*in, name, options);
    in->close();
    return image;
}

ImageHeader header_with(const std::string& name, const fs::path& path, std::span<const std::byte> encoded) {
    OIIO::Filesystem::IOMemReader proxy(encoded.data(), encoded.size());
    ClosesFd temp;
    auto in = open_reader(name, path, encoded, &proxy, temp.fd);
    ReadImageOptions any;
    any.max_pixels = std::numeric_limits<uint64_t>::max();
    const OIIO::ImageSpec& spec = in->spec();
    check_header(spec, name, any);
    const bool xyz = xyz_channels(spec).xyz;
    std::string colour_space = spec.get_string_attribute("oiio:ColorSpace");
    if (xyz) colour_space = "CIE XYZ";  // OpenImageIO calls every EXR "Linear"
    const auto [w, h] = displayed_size(spec);
    return {w, h, uint32_t(spec.nchannels), spec.format.c_str(), colour_space, xyz};
}

}  // namespace

Image read_image_rgb(const fs::path& file, const ReadImageOptions& options) {
    std::error_code ec;
    require(fs::is_regular_file(file, ec), file.string(), ": no such file");
    return read_with(file.string(), file, {}, options);
}

Image read_image_rgb(std::span<const std::byte> encoded, const std::string& name, const ReadImageOptions& options) {
    return read_with(name, {}, encoded, options);
}

ImageHeader read_image_header(const fs::path& file) {
    std::error_code ec;
    require(fs::is_regular_file(file, ec), file.string(), ": no such file");
    return header_with(file.string(), file, {});
}

ImageHeader read_image_header(std::span<const std::byte> encoded, const std::string& name) { return header_with(name, {}, encoded); }

void write_image(const fs::path& file, const Image& image, PixelFormat format, Sync sync) {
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
    fs::path temp = temporary_beside(file);
    temp += file.extension();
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
    commit_file(temp, file, sync);
}

}  // namespace btf
