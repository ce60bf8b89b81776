// Datasets: a set of RGB images of one flat sample, each under a known (light, view) direction pair.
//
// Dataset::open reads what a lab has:
//   - a Bonn UBO2003 folder, or a .zip of one: images whose names carry tl/pl/tv/pv angle tokens in
//     any spelling (see bonn_layout.h); the lights and views found must form a complete grid;
//   - a JSON manifest (a .json file, or a folder or .zip holding manifest.json) that lists image
//     files with their light and view vectors and optional RGB light intensity (proto/manifest.md);
//   - a Bonn UBO2014 .btf file (a factorised BTF with its directions inside; ubo2014_btf.h), decoded
//     as its images are read;
//   - what btf-synth writes (a Bonn folder).
// Opening checks the structure (tokens, directions, duplicates, missing pairs, that every listed file
// exists) and reads the first image's header for the size; read_image() checks every image's size and
// values. Every error names the file, archive member or manifest entry and what is wrong.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "image/image.h"
#include "model/directions.h"

namespace btf {
class Ubo2014File;
}

namespace btf {

// What a zip archive may expand to, checked on its directory when it is opened (before anything is
// inflated) and again on every member as it is read: a member's bytes are read in pieces, never
// allocated from its declared size, and must be exactly that size. Why: a 1.6 KB upload declaring a
// 4 GB member took 4.3 GB of memory; a 2 MB zip of one 2 GiB member took 426 s and 4.4 GB.
struct ArchiveLimits {
    uint64_t max_member_bytes = uint64_t{1} << 30;  // one member, uncompressed (1 GiB)
    // All members together, uncompressed: at most max(min_total_bytes, max_expansion x the archive's
    // size). Images are compressed already (PNG, EXR, JPEG: a zip of them expands ~1x; flat BMPs
    // ~20x); deflate reaches ~1000x on the runs of zeros a bomb is made of.
    uint64_t min_total_bytes = uint64_t{1} << 28;  // 256 MiB
    uint64_t max_expansion = 100;
};

// Where a dataset's files live: a folder or a zip archive. Paths are relative, '/'-separated.
class FileSource {
public:
    virtual ~FileSource() = default;
    // Every regular file, relative to the root, sorted.
    virtual std::vector<std::string> list() const = 0;
    virtual bool exists(const std::string& relative) const = 0;
    virtual std::vector<std::byte> read_bytes(const std::string& relative) const = 0;
    virtual Image read_image(const std::string& relative, const ReadImageOptions& options) const = 0;
    // What an image's header says (nothing is decoded).
    virtual ImageHeader image_header(const std::string& relative) const = 0;
    // How errors name a file: the path of a file in a folder, "archive.zip:member" for a member.
    virtual std::string display_name(const std::string& relative) const = 0;
    // The folder or archive itself.
    virtual const std::filesystem::path& root() const = 0;

    static std::shared_ptr<const FileSource> folder(const std::filesystem::path& dir);
    // Throws btf::Error naming the archive and member when the archive breaks `limits`.
    static std::shared_ptr<const FileSource> zip(const std::filesystem::path& archive, const ArchiveLimits& limits = {});
};

enum class DatasetFormat { bonn, manifest, ubo2014 };

struct DatasetOptions {
    // How 8/16-bit files are decoded (a manifest's "decode" overrides it).
    Decode decode = Decode::stored;
    // What the images' channels are (RGB, or CIE XYZ converted to linear sRGB; image.h): by default
    // as each file says.
    Colours colours = Colours::automatic;
    ArchiveLimits archive;  // a zip dataset's
};

struct DatasetSample {
    std::size_t light = 0;  // index into Dataset::lights()
    std::size_t view = 0;   // index into Dataset::views()
    std::string file;       // relative to the dataset's FileSource; empty in a .btf
    Vec3 intensity{1.0, 1.0, 1.0};  // the image is divided by it (per channel)
};

class Dataset {
public:
    // Opens a Bonn folder or .zip, a manifest (.json, or a folder / .zip with manifest.json), or a
    // UBO2014 .btf file (by its extension or its signature).
    static Dataset open(const std::filesystem::path& path, const DatasetOptions& options = {});

    const std::string& name() const { return name_; }
    const std::filesystem::path& path() const { return path_; }
    DatasetFormat format() const { return format_; }
    Decode decode() const { return decode_; }
    Colours colours() const { return colours_; }
    uint32_t width() const { return width_; }
    uint32_t height() const { return height_; }
    static constexpr uint32_t channels() { return 3; }
    // Distinct light and view directions, in the order samples refer to them.
    const DirectionSet& lights() const { return lights_; }
    const DirectionSet& views() const { return views_; }
    // Bonn datasets and .btf files: view-major, then light (sample = view * lights + light).
    // Manifests: file order.
    std::span<const DatasetSample> samples() const { return samples_; }
    std::size_t sample_count() const { return samples_.size(); }
    const Vec3& light_of(std::size_t sample) const { return lights_[samples_[sample].light]; }
    const Vec3& view_of(std::size_t sample) const { return views_[samples_[sample].view]; }
    // True when every (light, view) pair appears exactly once.
    bool is_grid() const { return samples_.size() == lights_.size() * views_.size(); }

    // The sample's image, RGB, divided by its light intensity. Throws btf::Error naming the file when
    // it cannot be read, its size differs from the dataset's, or it holds NaN/Inf.
    // `cancelled` is polled while it is read and decoded (ReadImageOptions::cancelled).
    Image read_image(std::size_t sample, const std::function<bool()>& cancelled = {}) const;
    // Every image of samples [first, first + count), each passed to consume(sample, image) once, on up
    // to `threads` threads at once (0: one per core): the way to read many. Image files are read
    // one per thread; a .btf is decoded a batch of at most 64 MiB of images at a time (one pass over
    // its spatial factor per batch).
    void read_images(std::size_t first, std::size_t count, unsigned threads, const std::function<bool()>& cancelled,
                     const std::function<void(std::size_t sample, Image& image)>& consume) const;
    // What the sample's image header says: its stored pixel type and colour space (nothing decoded).
    ImageHeader image_header(std::size_t sample) const;
    // The sample's file as stored (image datasets; a .btf has no file per sample).
    std::vector<std::byte> read_file_bytes(std::size_t sample) const;
    // Feeds everything the images are made from, in pieces, to `feed` (content hashing): per sample
    // its directions, intensity and file bytes; for a .btf the directions and the file's bytes.
    void feed_content(const std::function<void(const void*, std::size_t)>& feed) const;
    // The .btf file behind a ubo2014 dataset; null for the others.
    const Ubo2014File* ubo2014() const { return btf_file_.get(); }
    std::string display_name(std::size_t sample) const;
    // One line: name, format, size, directions.
    std::string summary() const;

private:
    static Dataset open_bonn(std::shared_ptr<const FileSource> source, const DatasetOptions& options);
    static Dataset open_manifest(std::shared_ptr<const FileSource> source, const std::string& manifest_file,
                                 const DatasetOptions& options);
    static Dataset open_ubo2014(const std::filesystem::path& file, const DatasetOptions& options);
    // A .btf's images of samples [first, first + count), converted from XYZ where chosen.
    std::vector<Image> decode_btf(std::size_t first, std::size_t count, unsigned threads,
                                  const std::function<bool()>& cancelled) const;
    void read_size_from_first_image();

    std::string name_;
    std::filesystem::path path_;
    DatasetFormat format_ = DatasetFormat::bonn;
    Decode decode_ = Decode::stored;
    Colours colours_ = Colours::automatic;
    uint32_t width_ = 0, height_ = 0;
    DirectionSet lights_, views_;
    std::vector<DatasetSample> samples_;
    std::shared_ptr<const FileSource> source_;
    std::shared_ptr<const Ubo2014File> btf_file_;
};

}  // namespace btf
