#include "data/dataset.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <numeric>

#include <OpenImageIO/imageio.h>
#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>
#include <zip.h>

#include "base/error.h"
#include "base/parallel.h"
#include "base/parse.h"
#include "data/bonn_layout.h"
#include "data/ubo2014_btf.h"

namespace btf {
namespace fs = std::filesystem;
namespace {

bool has_extension(const std::string& file, const char* ext) { return ascii_lower(fs::path(file).extension().string()) == ext; }

class FolderSource final : public FileSource {
public:
    explicit FolderSource(fs::path dir) : dir_(std::move(dir)) {}

    std::vector<std::string> list() const override {
        std::vector<std::string> out;
        try {
            for (const auto& entry : fs::recursive_directory_iterator(dir_, fs::directory_options::follow_directory_symlink))
                if (entry.is_regular_file()) out.push_back(fs::relative(entry.path(), dir_).generic_string());
        } catch (const fs::filesystem_error& e) {  // a symbolic link loop, a folder we may not read
            fail(dir_.string(), ": cannot list the dataset's files (", e.code().message(), e.path1().empty() ? "" : ": ",
                 e.path1().string(), ")");
        }
        std::sort(out.begin(), out.end());
        return out;
    }
    bool exists(const std::string& relative) const override { return fs::is_regular_file(dir_ / relative); }
    std::vector<std::byte> read_bytes(const std::string& relative) const override {
        const fs::path file = dir_ / relative;
        std::ifstream in(file, std::ios::binary);
        require(in.good(), file.string(), ": cannot open");
        in.seekg(0, std::ios::end);
        const auto size = static_cast<std::size_t>(in.tellg());
        in.seekg(0);
        std::vector<std::byte> bytes(size);
        in.read(reinterpret_cast<char*>(bytes.data()), static_cast<std::streamsize>(size));
        require(in.good() || size == 0, file.string(), ": read failed");
        return bytes;
    }
    Image read_image(const std::string& relative, const ReadImageOptions& options) const override {
        return read_image_rgb(dir_ / relative, options);
    }
    ImageHeader image_header(const std::string& relative) const override { return read_image_header(dir_ / relative); }
    std::string display_name(const std::string& relative) const override { return (dir_ / relative).string(); }
    const fs::path& root() const override { return dir_; }

private:
    fs::path dir_;
};

// A zip archive read in place through libzip; nothing is extracted to disk. One archive handle is
// shared by all readers, so access is serialised.
class ZipSource final : public FileSource {
public:
    ZipSource(fs::path archive, const ArchiveLimits& limits) : archive_(std::move(archive)), limits_(limits) {
        int error = 0;
        zip_ = zip_open(archive_.c_str(), ZIP_RDONLY, &error);
        if (!zip_) {
            zip_error_t ze;
            zip_error_init_with_code(&ze, error);
            std::string message = zip_error_strerror(&ze);
            zip_error_fini(&ze);
            fail(archive_.string(), ": cannot open zip archive (", message, ")");
        }
        try {
            check_members();
        } catch (...) {
            zip_discard(zip_);
            throw;
        }
    }

    ~ZipSource() override {
        if (zip_) zip_discard(zip_);
    }
    ZipSource(const ZipSource&) = delete;
    ZipSource& operator=(const ZipSource&) = delete;

    std::vector<std::string> list() const override {
        std::vector<std::string> out;
        for (const auto& [name, index] : members_) out.push_back(name);
        return out;  // std::map keeps them sorted
    }
    bool exists(const std::string& relative) const override { return members_.count(relative) != 0; }
    std::vector<std::byte> read_bytes(const std::string& relative) const override { return read_member(relative, {}); }
    Image read_image(const std::string& relative, const ReadImageOptions& options) const override {
        const auto bytes = read_member(relative, options.cancelled);
        return read_image_rgb(bytes, display_name(relative), options);
    }
    ImageHeader image_header(const std::string& relative) const override {
        return read_image_header(read_bytes(relative), display_name(relative));
    }
    std::string display_name(const std::string& relative) const override { return archive_.string() + ":" + relative; }
    const fs::path& root() const override { return archive_; }

private:
    // The member's bytes, read in pieces into a buffer that grows with what arrives (its declared size
    // is a claim, not an allocation), and exactly its declared size; `cancelled` is polled between
    // the pieces (btf::Cancelled when it returns true).
    std::vector<std::byte> read_member(const std::string& relative, const std::function<bool()>& cancelled) const {
        auto it = members_.find(relative);
        require(it != members_.end(), display_name(relative), ": no such member");
        const uint64_t declared = it->second.size;
        std::lock_guard lock(mutex_);
        zip_file_t* f = zip_fopen_index(zip_, it->second.index, 0);
        require(f != nullptr, display_name(relative), ": cannot open member (", zip_strerror(zip_), ")");
        const std::unique_ptr<zip_file_t, decltype(&zip_fclose)> closer(f, zip_fclose);
        constexpr std::size_t kPiece = std::size_t{1} << 20;
        std::vector<std::byte> bytes;
        bytes.reserve(std::size_t(std::min<uint64_t>(declared, 16 * kPiece)));  // a claim beyond 16 MiB grows as it arrives
        for (;;) {
            const std::size_t at = bytes.size();
            bytes.resize(at + kPiece);
            const zip_int64_t got = zip_fread(f, bytes.data() + at, kPiece);
            if (got < 0) fail(display_name(relative), ": cannot read member (", zip_file_strerror(f), ")");
            bytes.resize(at + std::size_t(got));
            require(bytes.size() <= declared, display_name(relative), ": holds more than the ", declared, " bytes its header declares");
            if (got == 0) break;
            if (cancelled && cancelled()) throw Cancelled();
        }
        require(bytes.size() == declared, display_name(relative), ": cannot read member (truncated: ", bytes.size(), " of the ",
                declared, " bytes its header declares)");
        return bytes;
    }

    // Lists the members and checks them against the limits (the constructor's part that may throw).
    void check_members() {
        const zip_int64_t n = zip_get_num_entries(zip_, 0);
        uint64_t total = 0;
        for (zip_int64_t i = 0; i < n; ++i) {
            const char* name = zip_get_name(zip_, static_cast<zip_uint64_t>(i), 0);
            if (!name) continue;
            std::string member = name;
            if (member.empty() || member.back() == '/') continue;
            // Members are only read, never extracted, but a name that climbs out of the archive is a
            // sign of a hostile or broken archive: refuse it.
            const fs::path p(member);
            if (p.is_absolute() || std::any_of(p.begin(), p.end(), [](const fs::path& c) { return c == ".."; }))
                fail(archive_.string(), ": member '", member, "' has an absolute path or '..'");
            const uint64_t size = declared_size(zip_uint64_t(i), member);
            require(size <= limits_.max_member_bytes, display_name(member), ": declares ", size,
                    " bytes uncompressed, over the limit of ", limits_.max_member_bytes, " per member");
            total += size;
            members_.emplace(member, Member{zip_uint64_t(i), size});
        }
        std::error_code ec;
        const uint64_t archive_bytes = fs::file_size(archive_, ec);
        const uint64_t allowed = std::max(limits_.min_total_bytes, limits_.max_expansion * (ec ? 0 : archive_bytes));
        require(total <= allowed, archive_.string(), ": its members declare ", total, " bytes uncompressed, ",
                double(total) / double(std::max<uint64_t>(archive_bytes, 1)), " times the archive's ", archive_bytes,
                " bytes; at most ", allowed, " are read (a zip bomb, or images that are not compressed: compress them)");
    }

    uint64_t declared_size(zip_uint64_t index, const std::string& member) const {
        zip_stat_t st;
        zip_stat_init(&st);
        require(zip_stat_index(zip_, index, 0, &st) == 0 && (st.valid & ZIP_STAT_SIZE), display_name(member),
                ": cannot stat member (", zip_strerror(zip_), ")");
        return st.size;
    }

    struct Member {
        zip_uint64_t index;
        uint64_t size;  // declared, uncompressed
    };
    fs::path archive_;
    ArchiveLimits limits_;
    zip_t* zip_ = nullptr;
    std::map<std::string, Member> members_;
    mutable std::mutex mutex_;
};

// Distinct directions in the order of first appearance, with a lookup by vector.
struct DirectionCollector {
    std::vector<Vec3> vectors;
    std::size_t add(const Vec3& v) {
        for (std::size_t i = 0; i < vectors.size(); ++i)
            if (glm::length(vectors[i] - v) < kSameDirectionTolerance) return i;
        vectors.push_back(v);
        return vectors.size() - 1;
    }
};

// Sorts directions by (theta, phi), the Bonn order, and returns old index -> new index.
std::vector<std::size_t> sort_bonn_order(std::vector<Vec3>& vectors) {
    std::vector<std::size_t> order(vectors.size());
    std::iota(order.begin(), order.end(), 0);
    auto key = [&](std::size_t i) {
        const Angles a = angles_from_direction(vectors[i]);
        // Round away float noise so that equal rings compare equal.
        return std::pair{std::round(a.theta_deg * 1e6), std::round(a.phi_deg * 1e6)};
    };
    std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return key(a) < key(b); });
    std::vector<std::size_t> remap(vectors.size());
    std::vector<Vec3> sorted;
    for (std::size_t k = 0; k < order.size(); ++k) {
        remap[order[k]] = k;
        sorted.push_back(vectors[order[k]]);
    }
    vectors = std::move(sorted);
    return remap;
}

std::string describe(const Angles& a) { return cat("(theta ", a.theta_deg, ", phi ", a.phi_deg, ")"); }

Vec3 json_vector(const nlohmann::json& v, const std::string& where) {
    require(v.is_array() && v.size() == 3 && std::all_of(v.begin(), v.end(), [](const auto& x) { return x.is_number(); }),
            where, ": expected an array of 3 numbers");
    return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

}  // namespace

std::shared_ptr<const FileSource> FileSource::folder(const fs::path& dir) { return std::make_shared<FolderSource>(dir); }
std::shared_ptr<const FileSource> FileSource::zip(const fs::path& archive, const ArchiveLimits& limits) {
    return std::make_shared<ZipSource>(archive, limits);
}

Dataset Dataset::open(const fs::path& path, const DatasetOptions& options) {
    std::error_code ec;
    require(fs::exists(path, ec), path.string(), ": no such file or folder");
    Dataset d;
    if (fs::is_directory(path)) {
        auto source = FileSource::folder(path);
        d = source->exists("manifest.json") ? open_manifest(source, "manifest.json", options) : open_bonn(source, options);
    } else if (has_extension(path.string(), ".json")) {
        d = open_manifest(FileSource::folder(path.parent_path().empty() ? "." : path.parent_path()),
                          path.filename().string(), options);
    } else if (has_extension(path.string(), ".zip")) {
        auto source = FileSource::zip(path, options.archive);
        // A manifest at the root, or inside the archive's single top folder.
        std::string manifest;
        for (const std::string& member : source->list())
            if (fs::path(member).filename() == "manifest.json" &&
                std::count(member.begin(), member.end(), '/') <= 1 && (manifest.empty() || member.size() < manifest.size()))
                manifest = member;
        d = manifest.empty() ? open_bonn(source, options) : open_manifest(source, manifest, options);
    } else if (has_extension(path.string(), ".btf") || Ubo2014File::has_signature(path)) {
        d = open_ubo2014(path, options);
    } else {
        fail(path.string(), ": not a dataset (expected a Bonn-layout folder or .zip, a manifest .json, or a UBO2014 .btf file)");
    }
    d.path_ = path;
    d.name_ = path.stem().string();
    if (d.name_.empty() || d.name_ == ".") d.name_ = fs::absolute(path).lexically_normal().parent_path().filename().string();
    if (!d.btf_file_) d.read_size_from_first_image();
    return d;
}

Dataset Dataset::open_bonn(std::shared_ptr<const FileSource> source, const DatasetOptions& options) {
    struct Entry {
        std::string file;
        BonnAngles angles;
        std::size_t light, view;
    };
    std::vector<Entry> entries;
    DirectionCollector lights, views;
    for (const std::string& file : source->list()) {
        if (!is_image_extension(fs::path(file).extension().string())) continue;
        const auto angles = parse_bonn_path(file);
        if (!angles) continue;  // an image without tokens (a preview, a mask) is not part of the BTF
        const std::string where = source->display_name(file);
        const Vec3 light = checked_hemisphere_direction(direction_from_angles(angles->light), where + ": light");
        const Vec3 view = checked_hemisphere_direction(direction_from_angles(angles->view), where + ": view");
        entries.push_back({file, *angles, lights.add(light), views.add(view)});
    }
    require(!entries.empty(), source->root().string(),
            ": no Bonn-layout images found (expected image names with tl/pl/tv/pv angle tokens, e.g. "
            "'tl015 pl060 tv030 pv090.png', or a manifest.json)");
    const auto light_remap = sort_bonn_order(lights.vectors);
    const auto view_remap = sort_bonn_order(views.vectors);

    Dataset d;
    d.format_ = DatasetFormat::bonn;
    d.decode_ = options.decode;
    d.colours_ = options.colours;
    d.source_ = std::move(source);
    d.lights_ = DirectionSet::from_vectors(lights.vectors, "light");
    d.views_ = DirectionSet::from_vectors(views.vectors, "view");
    const std::size_t nl = d.lights_.size(), nv = d.views_.size();
    std::vector<const Entry*> grid(nl * nv, nullptr);
    for (Entry& e : entries) {
        e.light = light_remap[e.light];
        e.view = view_remap[e.view];
        const Entry*& slot = grid[e.view * nl + e.light];
        if (slot)
            fail("duplicate direction pair: ", d.source_->display_name(slot->file), " and ", d.source_->display_name(e.file),
                 " both have light ", describe(e.angles.light), " and view ", describe(e.angles.view));
        slot = &e;
    }
    std::size_t missing = 0;
    std::string examples;
    for (std::size_t v = 0; v < nv; ++v)
        for (std::size_t l = 0; l < nl; ++l)
            if (!grid[v * nl + l]) {
                if (++missing <= 5)
                    examples += cat(examples.empty() ? "" : "; ", "light ", describe(angles_from_direction(d.lights_[l])),
                                    " view ", describe(angles_from_direction(d.views_[v])));
            }
    require(missing == 0, d.source_->root().string(), ": ", missing, " of ", nl * nv, " direction pairs (", nl,
            " lights x ", nv, " views) have no image, e.g. ", examples);
    d.samples_.reserve(grid.size());
    for (const Entry* e : grid) d.samples_.push_back({e->light, e->view, e->file, {1.0, 1.0, 1.0}});
    return d;
}

Dataset Dataset::open_manifest(std::shared_ptr<const FileSource> source, const std::string& manifest_file,
                               const DatasetOptions& options) {
    const std::string where = source->display_name(manifest_file);
    const auto bytes = source->read_bytes(manifest_file);
    nlohmann::json m;
    try {
        m = nlohmann::json::parse(reinterpret_cast<const char*>(bytes.data()),
                                  reinterpret_cast<const char*>(bytes.data()) + bytes.size());
    } catch (const nlohmann::json::exception& e) {  // parse errors, and numbers out of range ("1e400")
        fail(where, ": not valid JSON (", e.what(), ")");
    }
    require(m.is_object(), where, ": expected a JSON object");
    for (const auto& [key, value] : m.items())
        require(key == "format" || key == "version" || key == "decode" || key == "samples" || key == "name" ||
                    key == "description",
                where, ": unknown key '", key, "'");
    // Each field's type is checked before it is read: a mistyped one is named, never a JSON library
    // exception (the fuzzer found "format": 1 escaping as one).
    require(m.contains("format") && m["format"].is_string() && m["format"].get<std::string>() == "btf-manifest", where,
            ": \"format\" must be \"btf-manifest\"");
    require(m.contains("version") && m["version"].is_number_integer() && m["version"].get<int64_t>() == 1, where,
            ": \"version\" must be 1");
    Dataset d;
    d.format_ = DatasetFormat::manifest;
    d.decode_ = options.decode;
    d.colours_ = options.colours;
    if (m.contains("decode")) {
        const auto decode = m["decode"].is_string() ? m["decode"].get<std::string>() : "";
        require(decode == "stored" || decode == "srgb", where, ": \"decode\" must be \"stored\" or \"srgb\"");
        d.decode_ = decode == "srgb" ? Decode::srgb : Decode::stored;
    }
    require(m.contains("samples") && m["samples"].is_array() && !m["samples"].empty(), where,
            ": \"samples\" must be a non-empty array");
    const std::string base = fs::path(manifest_file).parent_path().generic_string();
    DirectionCollector lights, views;
    std::map<std::pair<std::size_t, std::size_t>, std::size_t> seen;
    const auto& samples = m["samples"];
    for (std::size_t i = 0; i < samples.size(); ++i) {
        const std::string at = cat(where, ": samples[", i, "]");
        const auto& s = samples[i];
        require(s.is_object(), at, ": expected an object");
        for (const auto& [key, value] : s.items())
            require(key == "image" || key == "light" || key == "view" || key == "intensity", at, ": unknown key '", key, "'");
        require(s.contains("image") && s["image"].is_string() && !s["image"].get<std::string>().empty(), at,
                ": \"image\" must be a file name");
        require(s.contains("light"), at, ": \"light\" is missing");
        require(s.contains("view"), at, ": \"view\" is missing");
        DatasetSample sample;
        const std::string image = s["image"].get<std::string>();
        const auto control = std::find_if(image.begin(), image.end(), [](unsigned char c) { return c < 0x20 || c == 0x7f; });
        require(control == image.end(), at, ": \"image\" holds control character ", int(static_cast<unsigned char>(*control)),
                " at position ", control - image.begin(), " (a file name has none)");
        // Relative to the manifest's folder. In a folder, paths may also be absolute or climb out of it
        // (a manifest beside images it does not own); an archive has no members outside itself.
        const fs::path image_path(image);
        sample.file = base.empty() || image_path.is_absolute() ? image_path.generic_string()
                                                               : base + "/" + image_path.generic_string();
        require(source->exists(sample.file), at, ": image '", image, "' does not exist (",
                source->display_name(sample.file), ")");
        sample.light = lights.add(checked_hemisphere_direction(json_vector(s["light"], at + ".light"), at + ".light"));
        sample.view = views.add(checked_hemisphere_direction(json_vector(s["view"], at + ".view"), at + ".view"));
        if (s.contains("intensity")) {
            const auto& v = s["intensity"];
            sample.intensity = v.is_number() ? Vec3(v.get<double>()) : json_vector(v, at + ".intensity");
            // The image is divided by it in float: a positive normal float, whose inverse is one too
            // (1e-320 passed "finite and positive" and turned the image into infinities).
            for (int c = 0; c < 3; ++c)
                require(sample.intensity[c] >= double(std::numeric_limits<float>::min()) * 4 &&
                            sample.intensity[c] <= 1.0 / (double(std::numeric_limits<float>::min()) * 4),
                        at, ": \"intensity\" must be a positive number between ", double(std::numeric_limits<float>::min()) * 4,
                        " and ", 1.0 / (double(std::numeric_limits<float>::min()) * 4), ", got ", sample.intensity[c]);
        }
        auto [it, inserted] = seen.emplace(std::pair{sample.light, sample.view}, i);
        require(inserted, at, ": duplicate direction pair: samples[", it->second, "] has the same light and view");
        d.samples_.push_back(std::move(sample));
    }
    d.lights_ = DirectionSet::from_vectors(lights.vectors, "light");
    d.views_ = DirectionSet::from_vectors(views.vectors, "view");
    d.source_ = std::move(source);
    return d;
}

Dataset Dataset::open_ubo2014(const fs::path& file, const DatasetOptions& options) {
    Dataset d;
    d.format_ = DatasetFormat::ubo2014;
    d.colours_ = options.colours;
    d.btf_file_ = Ubo2014File::open(file);
    const Ubo2014File& f = *d.btf_file_;
    d.width_ = f.width(), d.height_ = f.height();
    d.lights_ = DirectionSet::from_vectors({f.lights().begin(), f.lights().end()}, file.string() + ": light");
    d.views_ = DirectionSet::from_vectors({f.views().begin(), f.views().end()}, file.string() + ": view");
    d.samples_.reserve(f.sample_count());
    for (std::size_t v = 0; v < d.views_.size(); ++v)
        for (std::size_t l = 0; l < d.lights_.size(); ++l) d.samples_.push_back({l, v, "", {1.0, 1.0, 1.0}});
    return d;
}

std::vector<Image> Dataset::decode_btf(std::size_t first, std::size_t count, unsigned threads,
                                       const std::function<bool()>& cancelled) const {
    std::vector<Image> images(count);
    btf_file_->decode(first, count, images, threads, cancelled);
    const bool xyz = colours_ == Colours::xyz || (colours_ == Colours::automatic && btf_file_->names_xyz());
    if (xyz)
        for (Image& image : images)
            for (std::size_t t = 0; t < image.texel_count(); ++t) {
                float* p = &image.pixels[t * 3];
                const auto rgb = xyz_to_linear_srgb({p[0], p[1], p[2]});
                for (std::size_t c = 0; c < 3; ++c) p[c] = static_cast<float>(rgb[c]);
            }
    return images;
}

void Dataset::read_images(std::size_t first, std::size_t count, unsigned threads, const std::function<bool()>& cancelled,
                          const std::function<void(std::size_t, Image&)>& consume) const {
    require(first + count <= samples_.size(), "samples ", first, " to ", first + count, " are out of range (the dataset has ",
            samples_.size(), ")");
    if (!btf_file_) {
        parallel_for(first, first + count, threads, [&](std::size_t s) {
            Image image = read_image(s, cancelled);
            consume(s, image);
        });
        return;
    }
    // Each batch is one pass over the file's spatial factor; its images are then consumed in parallel.
    constexpr std::size_t kBatchBytes = std::size_t{64} << 20;
    const std::size_t image_bytes = std::size_t{width_} * height_ * channels() * sizeof(float);
    const std::size_t batch = std::clamp<std::size_t>(kBatchBytes / image_bytes, 1, std::max<std::size_t>(count, 1));
    for (std::size_t at = first; at < first + count; at += batch) {
        const std::size_t n = std::min(batch, first + count - at);
        std::vector<Image> images = decode_btf(at, n, threads, cancelled);
        parallel_for(0, n, threads, [&](std::size_t i) { consume(at + i, images[i]); });
    }
}

void Dataset::feed_content(const std::function<void(const void*, std::size_t)>& feed) const {
    if (btf_file_) {
        // The reader's conventions are part of what the values are: a new one makes a new key.
        const std::string reader = "ubo2014 reader 1";
        feed(reader.data(), reader.size());
    }
    for (std::size_t i = 0; i < samples_.size(); ++i) {
        const Vec3 dirs[3] = {light_of(i), view_of(i), samples_[i].intensity};
        feed(dirs, sizeof dirs);
        if (btf_file_) continue;
        const auto bytes = read_file_bytes(i);
        const uint64_t n = bytes.size();
        feed(&n, sizeof n);
        feed(bytes.data(), bytes.size());
    }
    if (btf_file_) btf_file_->feed_bytes(feed);
}

void Dataset::read_size_from_first_image() {
    const ImageHeader header = source_->image_header(samples_.front().file);
    require(header.width > 0 && header.height > 0, display_name(0), ": image has no pixels");
    width_ = header.width;
    height_ = header.height;
}

ImageHeader Dataset::image_header(std::size_t i) const {
    require(i < samples_.size(), "sample ", i, " is out of range (the dataset has ", samples_.size(), ")");
    if (btf_file_) {
        const unsigned bytes = btf_file_->scalar_bytes();
        const bool xyz = btf_file_->names_xyz();
        return {width_, height_, 3, bytes == 2 ? "half" : bytes == 4 ? "float" : "double", xyz ? "CIE XYZ" : "", xyz};
    }
    return source_->image_header(samples_[i].file);
}

Image Dataset::read_image(std::size_t i, const std::function<bool()>& cancelled) const {
    require(i < samples_.size(), "sample ", i, " is out of range (the dataset has ", samples_.size(), ")");
    if (btf_file_) return std::move(decode_btf(i, 1, 0, cancelled).front());
    const DatasetSample& s = samples_[i];
    ReadImageOptions options;
    options.decode = decode_;
    options.colours = colours_;
    options.expected_width = width_, options.expected_height = height_;  // checked on the header, before decoding
    options.cancelled = cancelled;
    Image image = source_->read_image(s.file, options);
    if (s.intensity != Vec3(1.0)) {
        const float scale[3] = {static_cast<float>(1.0 / s.intensity.x), static_cast<float>(1.0 / s.intensity.y),
                                static_cast<float>(1.0 / s.intensity.z)};
        for (std::size_t k = 0; k < image.pixels.size(); ++k) image.pixels[k] *= scale[k % 3];
    }
    return image;
}

std::vector<std::byte> Dataset::read_file_bytes(std::size_t i) const {
    require(!btf_file_, path_.string(), ": a .btf file has no file per sample");
    return source_->read_bytes(samples_.at(i).file);
}

std::string Dataset::display_name(std::size_t i) const {
    if (btf_file_) return cat(path_.string(), ": sample ", i, " (light ", samples_.at(i).light, ", view ", samples_[i].view, ")");
    return source_->display_name(samples_.at(i).file);
}

std::string Dataset::summary() const {
    const std::string format = format_ == DatasetFormat::bonn      ? "Bonn layout"
                               : format_ == DatasetFormat::manifest ? "manifest"
                                                                    : "UBO2014 .btf (!" + btf_file_->signature() + ")";
    return cat(name_, ": ", format, ", ", width_, "x", height_,
               " texels, ", samples_.size(), " images (", lights_.size(), " lights x ", views_.size(), " views",
               is_grid() ? "" : ", not a full grid", "), ", btf_file_ ? "decoded" : decode_ == Decode::srgb ? "sRGB decoded" : "stored values",
               colours_ == Colours::automatic ? "" : colours_ == Colours::xyz ? ", read as CIE XYZ" : ", read as RGB");
}

}  // namespace btf
