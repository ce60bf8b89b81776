// A float image in memory and its file I/O through OpenImageIO.
//
// Pixels are interleaved, row-major, top row first: value(x, y, c) = pixels[(y * width + x) * channels + c].
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "base/durable_file.h"

namespace btf {

struct Image {
    uint32_t width = 0;
    uint32_t height = 0;
    uint32_t channels = 0;
    std::vector<float> pixels;

    Image() = default;
    Image(uint32_t w, uint32_t h, uint32_t c, float fill = 0.0f)
        : width(w), height(h), channels(c), pixels(std::size_t{w} * h * c, fill) {}

    std::size_t texel_count() const { return std::size_t{width} * height; }
    float& at(uint32_t x, uint32_t y, uint32_t c) { return pixels[(std::size_t{y} * width + x) * channels + c]; }
    float at(uint32_t x, uint32_t y, uint32_t c) const {
        return pixels[(std::size_t{y} * width + x) * channels + c];
    }
};

// How 8- and 16-bit integer files are turned into floats. `stored`: the stored value divided by the
// type's maximum, so [0, 1] (the Bonn convention: the fit models the values as captured). `srgb`:
// the stored value decoded from the sRGB transfer curve to linear. Float files are always read as is.
enum class Decode { stored, srgb };

// What a file's three colour channels are. `automatic`: CIE XYZ where the file says so (channels
// named X, Y and Z, or OpenEXR chromaticities of the XYZ primaries: red (1, 0), green (0, 1), blue
// (0, 0), white (1/3, 1/3); the UTIA database's HDR images), RGB otherwise. `rgb`, `xyz`: so, whatever
// the file says (for files that do not say). XYZ is converted to the fit's linear RGB: the sRGB /
// Rec. 709 primaries with the D65 white (IEC 61966-2-1's matrix), so that a D65 white of luminance Y
// becomes (Y, Y, Y).
enum class Colours { automatic, rgb, xyz };
std::string_view colours_name(Colours colours);  // "auto", "rgb", "xyz"
std::optional<Colours> parse_colours(std::string_view name);
// CIE XYZ (D65) to linear sRGB.
std::array<double, 3> xyz_to_linear_srgb(const std::array<double, 3>& xyz);

struct ReadImageOptions {
    Decode decode = Decode::stored;
    Colours colours = Colours::automatic;
    // Checked on the header, before anything is decoded (a header may claim any size): the image's
    // size when known (0: any), and at most this many pixels (2^26: 8192 x 8192, 1 GiB as RGBA floats).
    uint32_t expected_width = 0, expected_height = 0;
    uint64_t max_pixels = uint64_t{1} << 26;
    // Polled while the pixels are decoded (between OpenImageIO's chunks of scanlines or tiles, and
    // between the pieces of an archive member read for it): returning true stops the read, which
    // throws btf::Cancelled. A large image is not decoded to its end for a job already cancelled.
    std::function<bool()> cancelled;
};

// Reads an image as RGB, as it is displayed: the file's orientation applied (EXIF Orientation, which
// JPEG and TIFF files may carry and OpenImageIO reports for a Radiance .hdr's resolution line, as
// ATRIUM's "+X W -Y H": columns stored left to right); one channel is replicated, alpha and extra
// channels are dropped. Sizes (here and in ImageHeader) are the displayed ones. The format
// is the one its extension names, and only that reader is tried (a file that is not what its name
// says is an error, not a search through every format OpenImageIO knows). Throws btf::Error naming
// `name` (the file or archive member) when it cannot be read or decoded, is truncated, is larger
// than the options allow, or holds a NaN or infinite value (with its pixel and channel).
Image read_image_rgb(const std::filesystem::path& file, const ReadImageOptions& options = {});
// The same, from the encoded bytes of a file (an archive member); `name` gives the format by its
// extension and names the source in errors. Formats whose reader cannot read from memory go through
// an unnamed temporary file (O_TMPFILE, or a 0600 file unlinked at once), which nothing else can
// open and which no crash leaves behind.
Image read_image_rgb(std::span<const std::byte> encoded, const std::string& name,
                     const ReadImageOptions& options = {});
// A file in `dir` with no name, readable and writable by this process only (O_TMPFILE, or a 0600
// file from mkostemp unlinked at once): the descriptor (the caller closes it), or -1 with errno set.
int unnamed_temporary_file(const std::filesystem::path& dir);
// What an image's header says, nothing decoded (read under the same rules, without the size limit).
struct ImageHeader {
    uint32_t width = 0, height = 0, channels = 0;
    std::string pixel_type;    // as stored: "uint8", "uint16", "half", "float" (OpenImageIO's names)
    std::string colour_space;  // what the file says of its colours (OpenImageIO's oiio:ColorSpace, or "CIE XYZ"); "" when it says nothing
    bool xyz = false;          // the file says its channels are CIE XYZ (Colours::automatic reads it so)
    bool integer() const { return pixel_type.starts_with("uint") || pixel_type.starts_with("int"); }
};
ImageHeader read_image_header(const std::filesystem::path& file);
ImageHeader read_image_header(std::span<const std::byte> encoded, const std::string& name);

// Pixel formats a writer can produce. PNG and JPEG files take uint8/uint16, EXR half/float.
enum class PixelFormat { uint8, uint16, half, float32 };

// Writes an image; integer formats store clamp(value, 0, 1) scaled and rounded (no transfer curve).
// The file appears whole or not at all: it is written beside the target and committed into place
// (durable_file.h; Sync::deferred for bulk writers that sync their folder's filesystem once).
void write_image(const std::filesystem::path& file, const Image& image, PixelFormat format, Sync sync = Sync::now);

// The sRGB transfer curve (IEC 61966-2-1), stored value -> linear.
double srgb_to_linear(double stored);

}  // namespace btf
