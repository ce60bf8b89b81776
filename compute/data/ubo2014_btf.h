// Bonn's UBO2014 `.btf` files: one file holding a whole BTF as a factorised matrix (DFMF: one per
// decorrelated colour channel; FMF: one for all channels), with its light and view directions
// inside (layout: docs/formats/ubo2014-btf.md, written from Bonn's btflib and Velinov's btf.hh).
//
// Ubo2014File::open reads and checks the header only: the signature, the meta block, the sampling,
// the size, and every matrix's shape and position, which must add up to the file's size exactly.
// The matrices stay on disk: decode() reads the angular rows of the samples it is asked for and
// streams the spatial rows in chunks with pread, so a file of any size is decoded in memory bounded
// by the images asked for (a batch) plus one chunk per thread. Errors name the file, the byte offset
// and the field.
//
// Values are what the images of a camera would hold, as every dataset reader of the project gives
// them (docs/CONVENTIONS.md): linear RGB after the file's colour model and range reduction (btflib's
// order), with the cosine of the light's polar angle included: a file whose cosine flag says the
// values lack it gets it multiplied in. Texel (x, y) is spatial row y * width + x, image row y the
// file's row y (btflib's orientation; btf.hh and btf-extractor flip the rows).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "image/image.h"
#include "model/directions.h"

namespace btf {

class Ubo2014File {
public:
    enum class Body { dfmf, fmf };

    // Throws btf::Error naming the file, the offset and the field where the header is truncated,
    // inconsistent or of a variant this reader does not take (PVF, a colour model without an RGB
    // conversion, other than 3 channels).
    static std::shared_ptr<const Ubo2014File> open(const std::filesystem::path& file);
    // Whether the file begins with '!' and a UBO2014 body name (DFMF, FMF, PVF): a file meant to be
    // one, whatever its extension.
    static bool has_signature(const std::filesystem::path& file);

    ~Ubo2014File();
    Ubo2014File(const Ubo2014File&) = delete;
    Ubo2014File& operator=(const Ubo2014File&) = delete;

    const std::filesystem::path& path() const { return path_; }
    const std::string& signature() const { return signature_; }  // without the '!', e.g. "DFMF08FCR"
    Body body() const { return body_; }
    uint32_t width() const { return width_; }
    uint32_t height() const { return height_; }
    // Unit vectors in the tangent frame, in the file's order; sample = view * lights + light.
    std::span<const Vec3> lights() const { return lights_; }
    std::span<const Vec3> views() const { return views_; }
    std::size_t sample_count() const { return lights_.size() * views_.size(); }
    const std::vector<std::string>& channel_names() const { return channel_names_; }
    // Whether the channels are named X, Y, Z: CIE XYZ, as images say it (Colours::automatic).
    bool names_xyz() const { return channel_names_ == std::vector<std::string>{"X", "Y", "Z"}; }
    bool cosine_in_file() const { return cosine_in_file_; }
    int colour_model() const { return colour_model_; }  // DFMF's; 0 (RGB) for FMF
    bool log_values() const { return log_values_; }     // FMF's range reduction: value = exp(v) - 1e-5
    unsigned scalar_bytes() const { return scalar_bytes_; }  // 2 (half), 4 (float) or 8 (double)
    std::vector<uint32_t> components() const;           // per channel (DFMF), or the one count (FMF)
    uint64_t file_bytes() const { return file_bytes_; }
    // Lines for people: the variant, the stored scalars, the components, the colour model, the cosine.
    std::vector<std::string> describe() const;

    // Decodes samples [first, first + count) into out[0 .. count) (width x height, 3 channels), on
    // up to `threads` threads (0: one per core); `cancelled` is polled between chunks (btf::Cancelled).
    // Throws btf::Error naming the sample and texel where a value is not finite, and the offset
    // where a read fails.
    void decode(std::size_t first, std::size_t count, std::span<Image> out, unsigned threads = 0,
                const std::function<bool()>& cancelled = {}) const;
    // Feeds the whole file, in pieces, to `feed` (content hashing).
    void feed_bytes(const std::function<void(const void*, std::size_t)>& feed) const;

    // One rank-K block of the factorisation: value(angular row a, texel t) = sum_k A[a][k] B[t][k].
    struct Factor {
        uint32_t components = 0;
        uint64_t angular_offset = 0, spatial_offset = 0;  // byte offsets of row 0 of each matrix
    };

private:
    Ubo2014File() = default;
    void read_rows(uint64_t offset, std::size_t rows, uint32_t components, float* out, const char* what) const;

    std::filesystem::path path_;
    int fd_ = -1;
    uint64_t file_bytes_ = 0;
    std::string signature_;
    Body body_ = Body::dfmf;
    uint32_t width_ = 0, height_ = 0;
    std::vector<Vec3> lights_, views_;
    std::vector<std::string> channel_names_;
    bool cosine_in_file_ = false, log_values_ = false;
    int colour_model_ = 0;
    double colour_mean_[3] = {0, 0, 0}, colour_matrix_[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
    unsigned scalar_bytes_ = 4;
    bool transposed_ = false;     // DFMF stored with the spatial factor first (btflib reads both)
    std::vector<Factor> factors_;  // DFMF: one per channel; FMF: one, angular row (sample * 3 + channel)
    uint32_t rotations_ = 0, meta_version_ = 0;
};

}  // namespace btf
