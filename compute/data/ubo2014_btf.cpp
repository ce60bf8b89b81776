#include "data/ubo2014_btf.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <fcntl.h>
#include <numbers>
#include <sys/stat.h>
#include <unistd.h>

#include <Eigen/Core>
#include <Imath/half.h>

#include "base/error.h"
#include "base/parallel.h"

namespace btf {
namespace fs = std::filesystem;
static_assert(std::endian::native == std::endian::little, "the .btf reader reads little-endian fields in place");

namespace {

// The range reduction's and colour model 11's epsilon (btflib's default; a file cannot change it).
constexpr double kLogEpsilon = 1e-5;

// Every signature the format has, longest first: the one that prefixes the file is its signature
// (nothing terminates it). 'R': rotations follow the size; 'E': FMF's extended header.
constexpr std::array<std::string_view, 8> kSignatures = {"DFMF08FCR", "FMF12FCER", "DFMF08FC", "FMF12FCE",
                                                         "FMF06FCR",  "PVF06FCR",  "FMF06FC",  "PVF06FC"};

struct ColourModel {
    int code;
    const char* name;
};
// btflib's colour models (undecorrelate.m) with a conversion to RGB; 2 (Lab) and 5, 6 (spectral) have none.
constexpr std::array<ColourModel, 8> kColourModels = {{{0, "RGB"},
                                                       {1, "YUV"},
                                                       {3, "PCA"},
                                                       {4, "YCoCg"},
                                                       {9, "log Y, UV"},
                                                       {10, "log Y, log U, log V"},
                                                       {11, "log Y, U/Y, V/Y"},
                                                       {12, "log RGB"}}};
const char* colour_model_name(int code) {
    for (const ColourModel& m : kColourModels)
        if (m.code == code) return m.name;
    return nullptr;
}

const char* scalar_name(unsigned bytes) { return bytes == 2 ? "half" : bytes == 4 ? "float" : "double"; }

uint64_t checked_product(uint64_t a, uint64_t b, uint64_t c = 1) {
    uint64_t ab = 0, abc = 0;
    if (__builtin_mul_overflow(a, b, &ab) || __builtin_mul_overflow(ab, c, &abc)) return UINT64_MAX;
    return abc;
}

void pread_exactly(int fd, void* out, std::size_t bytes, uint64_t offset, const fs::path& file, const std::string& what) {
    auto* p = static_cast<char*>(out);
    while (bytes > 0) {
        const ssize_t n = ::pread(fd, p, bytes, static_cast<off_t>(offset));
        if (n < 0 && errno == EINTR) continue;
        if (n < 0) fail(file.string(), ": cannot read ", what, " at byte ", offset, " (", std::strerror(errno), ")");
        if (n == 0) fail(file.string(), ": ", what, " at byte ", offset, " is cut short (the file ends there)");
        p += n;
        bytes -= static_cast<std::size_t>(n);
        offset += static_cast<uint64_t>(n);
    }
}

// Sequential reading of the header's fields, every one named: a field the file ends inside is
// reported with its offset and name, never read past the end.
class FieldReader {
public:
    FieldReader(int fd, uint64_t size, const fs::path& file) : fd_(fd), size_(size), file_(file) {}
    uint64_t offset() const { return offset_; }
    uint64_t left() const { return size_ - offset_; }
    void seek(uint64_t offset) { offset_ = std::min(offset, size_); }

    template <class T>
    T read(const std::string& field) {
        T value{};
        need(sizeof(T), field);
        pread_exactly(fd_, &value, sizeof(T), offset_, file_, field);
        offset_ += sizeof(T);
        return value;
    }
    std::string read_text(uint64_t bytes, const std::string& field) {
        need(bytes, field);
        std::string text(static_cast<std::size_t>(bytes), '\0');
        pread_exactly(fd_, text.data(), text.size(), offset_, file_, field);
        offset_ += bytes;
        text.resize(std::strlen(text.c_str()));  // fixed-size fields are NUL-padded
        return text;
    }
    void skip(uint64_t bytes, const std::string& field) {
        need(bytes, field);
        offset_ += bytes;
    }
    // Where a field's bytes start, checked to lie wholly inside the file.
    uint64_t take(uint64_t bytes, const std::string& field) {
        const uint64_t at = offset_;
        skip(bytes, field);
        return at;
    }
    [[noreturn]] void corrupt(uint64_t at, const std::string& field, const std::string& why) const {
        fail(file_.string(), ": byte ", at, ", ", field, ": ", why);
    }

private:
    void need(uint64_t bytes, const std::string& field) const {
        if (bytes > left())
            fail(file_.string(), ": truncated: ", field, " at byte ", offset_, " needs ",
                 bytes == UINT64_MAX ? std::string("more") : cat(bytes), " bytes, the file has ", left(),
                 " after it (", size_, " bytes in all)");
    }
    int fd_;
    uint64_t size_, offset_ = 0;
    const fs::path& file_;
};

// The colour model's values of one texel to linear RGB (btflib's undecorrelate.m).
std::array<double, 3> to_rgb(int model, const std::array<double, 3>& v, const double* mean, const double* matrix) {
    auto yuv = [](double y, double u, double w) {
        return std::array<double, 3>{y + 1.13983 * w, y - 0.39465 * u - 0.5806 * w, y + 2.03211 * u};
    };
    switch (model) {
    case 0: return v;
    case 1: return yuv(v[0], v[1], v[2]);
    case 3: {
        std::array<double, 3> rgb{};
        for (std::size_t j = 0; j < 3; ++j)
            rgb[j] = v[0] * matrix[j] + v[1] * matrix[3 + j] + v[2] * matrix[6 + j] + mean[j];
        return rgb;
    }
    case 4: return {v[0] + v[1] - v[2], v[0] + v[2], v[0] - v[1] - v[2]};
    case 9: return yuv(std::exp(v[0]) - kLogEpsilon, v[1], v[2]);
    case 10: {
        auto signed_log = [](double x) { return std::copysign(std::exp(std::abs(x)) * kLogEpsilon, x); };
        return yuv(std::exp(v[0]) - kLogEpsilon, signed_log(v[1]), signed_log(v[2]));
    }
    case 11: {
        const double y = std::exp(v[0]) - kLogEpsilon;
        return yuv(y, v[1] * (y + kLogEpsilon), v[2] * (y + kLogEpsilon));
    }
    case 12: return {std::exp(v[0]) - kLogEpsilon, std::exp(v[1]) - kLogEpsilon, std::exp(v[2]) - kLogEpsilon};
    default: fail("colour model ", model, " has no conversion");  // open() refuses such files
    }
}

}  // namespace

bool Ubo2014File::has_signature(const fs::path& file) {
    std::error_code ec;
    if (!fs::is_regular_file(file, ec)) return false;
    const int fd = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) return false;
    char head[5] = {};
    const ssize_t n = ::pread(fd, head, sizeof head, 0);
    ::close(fd);
    const std::string_view text(head, n > 0 ? static_cast<std::size_t>(n) : 0);
    return text.starts_with("!DFMF") || text.starts_with("!FMF") || text.starts_with("!PVF");
}

Ubo2014File::~Ubo2014File() {
    if (fd_ >= 0) ::close(fd_);
}

std::shared_ptr<const Ubo2014File> Ubo2014File::open(const fs::path& file) {
    std::shared_ptr<Ubo2014File> f(new Ubo2014File());
    f->path_ = file;
    f->fd_ = ::open(file.c_str(), O_RDONLY | O_CLOEXEC);
    require(f->fd_ >= 0, file.string(), ": cannot open (", std::strerror(errno), ")");
    struct stat st {};
    require(::fstat(f->fd_, &st) == 0 && S_ISREG(st.st_mode), file.string(), ": not a regular file");
    f->file_bytes_ = static_cast<uint64_t>(st.st_size);
    FieldReader in(f->fd_, f->file_bytes_, file);

    // The signature.
    const std::string head = in.read_text(std::min<uint64_t>(10, in.left()), "signature");
    require(head.starts_with("!"), file.string(), ": not a UBO2014 .btf file (it does not begin with '!' and a signature such as !DFMF08FCR)");
    for (std::string_view s : kSignatures)
        if (std::string_view(head).substr(1).starts_with(s)) {
            f->signature_ = std::string(s);
            break;
        }
    if (f->signature_.empty()) {
        std::string known;
        for (std::string_view s : kSignatures) known += cat(known.empty() ? "" : ", ", "!", s);
        in.corrupt(0, "signature", cat("'", head.substr(0, std::min<std::size_t>(head.size(), 10)), "' is not one this reader knows (", known, ")"));
    }
    if (f->signature_.starts_with("PVF"))
        in.corrupt(0, "signature", cat("!", f->signature_, " is a per-view factorisation (PVF); this reader takes DFMF and FMF files"));
    f->body_ = f->signature_.starts_with("DFMF") ? Body::dfmf : Body::fmf;
    const bool rotations = f->signature_.back() == 'R';
    const bool extended = f->signature_.find('E') != std::string::npos;
    in.seek(1 + f->signature_.size());

    // The meta block, whose first field is its own size.
    const uint64_t meta_at = in.offset();
    const auto meta_bytes = in.read<uint32_t>("meta block size");
    f->meta_version_ = in.read<uint32_t>("meta block version");
    if (f->meta_version_ < 1) in.corrupt(meta_at + 4, "meta block version", "is 0 (versions start at 1)");
    in.read_text(80, "meta block: measurement setup");
    in.read_text(80, "meta block: image sensor");
    in.read_text(80, "meta block: light source");
    in.skip(4 + 12, "meta block: pixels per mm and RGB scale");
    if (f->meta_version_ > 1) f->cosine_in_file_ = in.read<uint32_t>("meta block: cosine flag") != 0;
    if (f->meta_version_ > 2) {
        const auto xml_bytes = in.read<uint32_t>("meta block: XML length");
        in.skip(xml_bytes, "meta block: XML");
    }
    uint32_t channels = 3;
    f->channel_names_ = {"R", "G", "B"};
    if (f->meta_version_ > 3) {
        const uint64_t at = in.offset();
        channels = in.read<uint32_t>("meta block: channel count");
        if (channels != 3)
            in.corrupt(at, "meta block: channel count", cat(channels, " channels; this reader takes files of 3 (RGB or a decorrelated colour model)"));
        f->channel_names_.clear();
        for (uint32_t c = 0; c < channels; ++c) {
            const auto name_bytes = in.read<uint32_t>(cat("meta block: channel ", c, " name length"));
            if (name_bytes > 256) in.corrupt(in.offset() - 4, cat("meta block: channel ", c, " name length"), cat(name_bytes, " bytes is not a name"));
            f->channel_names_.push_back(in.read_text(name_bytes, cat("meta block: channel ", c, " name")));
        }
    }
    const uint64_t meta_read = in.offset() - meta_at;
    if (f->meta_version_ > 4 && meta_bytes > meta_read) in.skip(meta_bytes - meta_read, "meta block: fields of a newer version");
    if (in.offset() - meta_at != meta_bytes)
        in.corrupt(meta_at, "meta block size", cat("says ", meta_bytes, " bytes, but the fields of version ", f->meta_version_, " take ", in.offset() - meta_at));

    // The sampling: every view with its own copy of the light list (the same in every real file).
    const uint64_t views_at = in.offset();
    const auto view_count = in.read<uint32_t>("view count");
    if (view_count == 0) in.corrupt(views_at, "view count", "is 0");
    uint32_t light_count = 0;
    auto direction = [&](float theta, float phi, const std::string& what) {
        if (!std::isfinite(theta) || !std::isfinite(phi)) in.corrupt(in.offset() - 8, what, "an angle is not a number");
        const double deg = 180.0 / std::numbers::pi;
        return checked_hemisphere_direction(direction_from_angles({double(theta) * deg, double(phi) * deg}),
                                            cat(file.string(), ": byte ", in.offset() - 8, ", ", what));
    };
    for (uint32_t v = 0; v < view_count; ++v) {
        const auto theta = in.read<float>(cat("view ", v, " theta"));
        const auto phi = in.read<float>(cat("view ", v, " phi"));
        f->views_.push_back(direction(theta, phi, cat("view ", v)));
        const uint64_t count_at = in.offset();
        const auto n = in.read<uint32_t>(cat("view ", v, " light count"));
        if (v == 0) {
            if (n == 0) in.corrupt(count_at, "view 0 light count", "is 0");
            light_count = n;
            for (uint32_t l = 0; l < n; ++l) {
                const auto lt = in.read<float>(cat("light ", l, " theta"));
                const auto lp = in.read<float>(cat("light ", l, " phi"));
                f->lights_.push_back(direction(lt, lp, cat("light ", l)));
            }
        } else {
            if (n != light_count)
                in.corrupt(count_at, cat("view ", v, " light count"), cat(n, " lights, but view 0 has ", light_count, " (the format needs the same lights for every view)"));
            in.skip(uint64_t{n} * 8, cat("view ", v, " lights"));
        }
    }
    const uint64_t size_at = in.offset();
    f->width_ = in.read<uint32_t>("width");
    f->height_ = in.read<uint32_t>("height");
    if (f->width_ == 0 || f->height_ == 0 || f->width_ > 65536 || f->height_ > 65536)
        in.corrupt(size_at, "width and height", cat(f->width_, "x", f->height_, " texels is not a texture size (1 to 65536 each)"));
    if (rotations) {
        f->rotations_ = in.read<uint32_t>("rotation count");
        in.skip(uint64_t{f->rotations_} * 36, "rotations");
    }

    const uint64_t directions = uint64_t{light_count} * view_count;
    const uint64_t texels = uint64_t{f->width_} * f->height_;
    // One factor's scalar size, component count and matrix shape, then its singular values (folded
    // into the spatial matrix already: skipped) and its two matrices.
    auto read_matrices = [&](const std::string& name, uint32_t components, unsigned scalar, uint64_t angular_rows,
                             uint64_t rows_at, uint32_t rows, uint32_t columns) {
        Factor factor;
        factor.components = components;
        bool spatial_first = false;
        if (rows == angular_rows && columns == texels) {
        } else if (f->body_ == Body::dfmf && rows == texels && columns == angular_rows) {
            spatial_first = true;  // btflib's other orientation: the images stacked as columns
        } else {
            in.corrupt(rows_at, name + " rows and columns",
                       cat(rows, " x ", columns, ", but ", light_count, " lights x ", view_count, " views",
                           f->body_ == Body::fmf ? " x 3 channels" : "", " and ", f->width_, "x", f->height_, " texels need ",
                           angular_rows, " x ", texels));
        }
        if (!f->factors_.empty() && f->transposed_ != spatial_first) in.corrupt(rows_at, name + " rows and columns", "the channels' matrices are stored in different orientations");
        f->transposed_ = spatial_first;
        in.skip(checked_product(components, scalar), name + " singular values");
        const uint64_t first_bytes = checked_product(spatial_first ? texels : angular_rows, components, scalar);
        const uint64_t first_at = in.take(first_bytes, name + (spatial_first ? " U (spatial, texel rows)" : " U (angular, direction rows)"));
        const uint64_t second_bytes = checked_product(spatial_first ? angular_rows : texels, components, scalar);
        const uint64_t second_at = in.take(second_bytes, name + (spatial_first ? " SxV (angular, direction rows)" : " SxV (spatial, texel rows)"));
        factor.angular_offset = spatial_first ? second_at : first_at;
        factor.spatial_offset = spatial_first ? first_at : second_at;
        f->factors_.push_back(factor);
    };
    auto scalar_size = [&](const std::string& field) {
        const uint64_t at = in.offset();
        const auto bytes = in.read<uint8_t>(field);
        if (bytes != 2 && bytes != 4 && bytes != 8) in.corrupt(at, field, cat(int(bytes), " is not a scalar size (2: half, 4: float, 8: double)"));
        if (!f->factors_.empty() && bytes != f->scalar_bytes_)
            in.corrupt(at, field, cat(int(bytes), " bytes, but the first channel's scalars have ", f->scalar_bytes_));
        f->scalar_bytes_ = bytes;
        return unsigned{bytes};
    };
    auto component_count = [&](const std::string& field) {
        const uint64_t at = in.offset();
        const auto k = in.read<uint32_t>(field);
        if (k == 0) in.corrupt(at, field, "is 0");
        return k;
    };

    if (f->body_ == Body::dfmf) {
        in.read<uint32_t>("DFMF component count");
        const uint64_t model_at = in.offset();
        f->colour_model_ = in.read<int32_t>("DFMF colour model");
        if (!colour_model_name(f->colour_model_))
            in.corrupt(model_at, "DFMF colour model",
                       cat(f->colour_model_, " has no conversion to RGB here (this reader converts 0 RGB, 1 YUV, 3 PCA, 4 YCoCg, "
                                             "9-11 log-luminance YUV, 12 log RGB)"));
        for (double& m : f->colour_mean_) m = double(in.read<float>("DFMF colour mean"));
        for (double& m : f->colour_matrix_) m = double(in.read<float>("DFMF colour matrix"));
        for (uint32_t c = 0; c < channels; ++c) {
            const std::string name = cat("channel ", c);
            const unsigned scalar = scalar_size(name + " scalar size");
            const uint32_t k = component_count(name + " component count");
            const uint64_t rows_at = in.offset();
            const auto rows = in.read<uint32_t>(name + " rows");
            const auto columns = in.read<uint32_t>(name + " columns");
            read_matrices(name, k, scalar, directions, rows_at, rows, columns);
        }
    } else {
        if (extended) {
            const auto version = in.read<uint8_t>("FMF extended header version");
            if (version >= 1) f->log_values_ = in.read<uint32_t>("FMF range reduction") != 0;
            if (version >= 2) {
                const auto map_w = in.read<uint32_t>("FMF height map width");
                const auto map_h = in.read<uint32_t>("FMF height map height");
                const uint64_t bytes = checked_product(map_w, map_h, 2);
                in.skip(bytes, "FMF height map");
            }
        }
        const uint32_t k = component_count("FMF component count");
        const unsigned scalar = scalar_size("FMF scalar size");
        const uint64_t again_at = in.offset();
        const auto k_again = in.read<uint32_t>("FMF component count (repeated)");
        if (k_again != k) in.corrupt(again_at, "FMF component count (repeated)", cat(k_again, ", but the first count says ", k));
        const uint64_t rows_at = in.offset();
        const auto rows = in.read<uint32_t>("FMF rows");
        const auto columns = in.read<uint32_t>("FMF columns");
        read_matrices("FMF", k, scalar, directions * channels, rows_at, rows, columns);
    }
    if (in.left() != 0)
        in.corrupt(in.offset(), "end of the last matrix",
                   cat(in.left(), " more bytes follow it (the format has nothing after its matrices: a different variant, or a damaged file)"));
    return f;
}

std::vector<uint32_t> Ubo2014File::components() const {
    std::vector<uint32_t> k;
    for (const Factor& f : factors_) k.push_back(f.components);
    return k;
}

std::vector<std::string> Ubo2014File::describe() const {
    std::string k;
    for (uint32_t c : components()) k += cat(k.empty() ? "" : "/", c);
    std::string names;
    for (const std::string& n : channel_names_) names += cat(names.empty() ? "" : ", ", n);
    std::vector<std::string> lines;
    lines.push_back(cat("UBO2014 .btf, !", signature_, ": ", body_ == Body::dfmf ? "decorrelated full matrix factorisation (DFMF)" : "full matrix factorisation (FMF)",
                        transposed_ ? ", spatial factor first" : "", ", meta block version ", meta_version_, ", ", file_bytes_, " bytes"));
    lines.push_back(cat(scalar_name(scalar_bytes_), " scalars, ", k, " components", body_ == Body::dfmf ? " per channel" : "",
                        "; channels ", names));
    lines.push_back(body_ == Body::dfmf ? cat("colour model ", colour_model_, " (", colour_model_name(colour_model_), "), converted to linear RGB")
                                        : cat(log_values_ ? "logarithmic values (exp(v) - 1e-5)" : "linear values", ", RGB"));
    lines.push_back(cosine_in_file_ ? "cosine of the light angle: in the values (as a camera sees them)"
                                    : "cosine of the light angle: not in the values; the reader multiplies it in");
    if (rotations_ > 0) lines.push_back(cat(rotations_, " local frame rotations (not used)"));
    return lines;
}

void Ubo2014File::read_rows(uint64_t offset, std::size_t rows, uint32_t components, float* out, const char* what) const {
    const std::size_t values = rows * components;
    if (scalar_bytes_ == 4) {
        pread_exactly(fd_, out, values * 4, offset, path_, what);
        return;
    }
    std::vector<std::byte> raw(values * scalar_bytes_);
    pread_exactly(fd_, raw.data(), raw.size(), offset, path_, what);
    if (scalar_bytes_ == 2) {
        for (std::size_t i = 0; i < values; ++i) {
            uint16_t bits;
            std::memcpy(&bits, raw.data() + 2 * i, 2);
            out[i] = float(Imath::half(Imath::half::FromBits, bits));
        }
    } else {
        for (std::size_t i = 0; i < values; ++i) {
            double d;
            std::memcpy(&d, raw.data() + 8 * i, 8);
            out[i] = static_cast<float>(d);
        }
    }
}

void Ubo2014File::decode(std::size_t first, std::size_t count, std::span<Image> out, unsigned threads,
                         const std::function<bool()>& cancelled) const {
    require(first + count <= sample_count() && out.size() >= count, path_.string(), ": samples ", first, " to ", first + count,
            " asked for, the file has ", sample_count());
    if (count == 0) return;
    const std::size_t texels = std::size_t{width_} * height_;
    const std::size_t per_sample = body_ == Body::dfmf ? 1 : 3;  // angular rows per sample, per factor
    using RowMajor = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

    // The batch's angular rows, per factor.
    std::vector<RowMajor> angular;
    uint32_t components_total = 0;
    for (const Factor& f : factors_) {
        RowMajor a(static_cast<Eigen::Index>(count * per_sample), f.components);
        read_rows(f.angular_offset + uint64_t{first} * per_sample * f.components * scalar_bytes_, count * per_sample,
                  f.components, a.data(), "angular rows");
        angular.push_back(std::move(a));
        components_total += f.components;
    }
    for (std::size_t i = 0; i < count; ++i) out[i] = Image(width_, height_, 3);

    // Texel chunks of about 256 KiB of spatial rows and at most 4 MiB of products each.
    const std::size_t by_rows = (std::size_t{256} << 10) / (std::size_t{components_total} * sizeof(float));
    const std::size_t by_products = (std::size_t{4} << 20) / (count * 3 * sizeof(float));
    const std::size_t chunk = std::clamp<std::size_t>(std::min(by_rows, by_products), 1, texels);
    const std::size_t chunks = (texels + chunk - 1) / chunk;
    parallel_for(0, chunks, threads, [&](std::size_t index) {
        if (cancelled && cancelled()) throw Cancelled();
        const std::size_t t0 = index * chunk, m = std::min(chunk, texels - t0);
        std::vector<RowMajor> products;
        for (std::size_t fi = 0; fi < factors_.size(); ++fi) {
            const Factor& f = factors_[fi];
            RowMajor spatial(static_cast<Eigen::Index>(m), f.components);
            read_rows(f.spatial_offset + uint64_t{t0} * f.components * scalar_bytes_, m, f.components, spatial.data(), "spatial rows");
            // Each value summed over k in order, vectorised across texels: the same bits whatever the
            // batch and the chunk (a blocked matrix product's order depends on its shape).
            const RowMajor spatial_t = spatial.transpose();
            const RowMajor& a = angular[fi];
            RowMajor product = RowMajor::Zero(a.rows(), static_cast<Eigen::Index>(m));
            for (Eigen::Index r = 0; r < a.rows(); ++r)
                for (Eigen::Index k = 0; k < a.cols(); ++k) product.row(r) += a(r, k) * spatial_t.row(k);
            products.push_back(std::move(product));
        }
        for (std::size_t i = 0; i < count; ++i) {
            const std::size_t sample = first + i;
            const double cosine = cosine_in_file_ ? 1.0 : lights_[sample % lights_.size()].z;
            float* pixels = out[i].pixels.data();
            for (std::size_t j = 0; j < m; ++j) {
                std::array<double, 3> v{};
                for (std::size_t c = 0; c < 3; ++c) {
                    const auto col = static_cast<Eigen::Index>(j);
                    v[c] = body_ == Body::dfmf ? products[c](static_cast<Eigen::Index>(i), col)
                                               : products[0](static_cast<Eigen::Index>(i * 3 + c), col);
                }
                std::array<double, 3> rgb = to_rgb(colour_model_, v, colour_mean_, colour_matrix_);
                for (std::size_t c = 0; c < 3; ++c) {
                    double value = log_values_ ? std::exp(rgb[c]) - kLogEpsilon : rgb[c];
                    value *= cosine;
                    if (!std::isfinite(value) || std::abs(value) > double(std::numeric_limits<float>::max()))
                        fail(path_.string(), ": sample ", sample, " (light ", sample % lights_.size(), ", view ", sample / lights_.size(),
                             "), texel (", (t0 + j) % width_, ", ", (t0 + j) / width_, ") channel ", c,
                             " decodes to ", value, " (not a finite value: a damaged file)");
                    pixels[(t0 + j) * 3 + c] = static_cast<float>(value);
                }
            }
        }
    });
}

void Ubo2014File::feed_bytes(const std::function<void(const void*, std::size_t)>& feed) const {
    std::vector<std::byte> piece(std::size_t{1} << 20);
    for (uint64_t at = 0; at < file_bytes_; at += piece.size()) {
        const std::size_t n = static_cast<std::size_t>(std::min<uint64_t>(piece.size(), file_bytes_ - at));
        pread_exactly(fd_, piece.data(), n, at, path_, "bytes");
        feed(piece.data(), n);
    }
}

}  // namespace btf
