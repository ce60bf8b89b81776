#include "datasets.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <system_error>
#include <unistd.h>

#include "base/error.h"
#include "data/bonn_layout.h"
#include "image/image.h"
#include "model/directions.h"
#include "synth/synth.h"

namespace btf::bench {
namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

std::string quoted(const std::string& s) {
    std::string out = "'";
    for (char c : s) {
        if (c == '\'') out += "'\\''";
        else out += c;
    }
    return out + "'";
}

// A fresh sibling folder to write into before renaming it to `target`.
fs::path staging_dir(const fs::path& target) {
    fs::path tmp = target;
    tmp += ".partial-" + std::to_string(getpid());
    std::error_code ec;
    fs::remove_all(tmp, ec);
    fs::create_directories(tmp);
    return tmp;
}

void commit_dir(const fs::path& tmp, const fs::path& target) {
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) {
        fs::remove_all(tmp, ec);
        if (!fs::exists(target)) fail("cannot rename ", tmp.string(), " to ", target.string());
    }
}

void write_text(const fs::path& file, const std::string& text) {
    std::ofstream out(file, std::ios::binary);
    out << text;
    require(bool(out), "cannot write ", file.string());
}

template <class T>
T get_or(const nlohmann::json& spec, const char* key, T fallback) {
    return spec.contains(key) ? spec.at(key).get<T>() : fallback;
}

std::vector<uint32_t> window_of(const nlohmann::json& spec, const char* key) {
    std::vector<uint32_t> w = spec.at(key).get<std::vector<uint32_t>>();
    require(w.size() == 4 && w[2] > 0 && w[3] > 0, key, " must be [x, y, width, height] with a positive size");
    return w;
}

// ---- synthetic ----

PreparedDataset synth(PreparedDataset d, const DataSources& sources) {
    SynthOptions o;
    o.preset = get_or<std::string>(d.spec, "preset", "corduroy");
    o.width = o.height = get_or<uint32_t>(d.spec, "size", 16);
    o.seed = get_or<uint64_t>(d.spec, "seed", 1);
    const std::size_t step = get_or<std::size_t>(d.spec, "view_step", 1);
    require(step >= 1, d.name, ": view_step must be at least 1");
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<Vec3> views;
    for (std::size_t v = 0; v < bonn.size(); v += step) views.push_back(bonn[v]);
    d.path = sources.cache / cat("synth-", o.preset, "-", o.width, "-v", step, "-s", o.seed);
    d.description = cat("btf-synth ", o.preset, " ", o.width, "x", o.height, ", 81 lights x ", views.size(), " views, seed ", o.seed);
    if (!fs::exists(d.path)) {
        const auto t0 = Clock::now();
        write_synth_bonn(SynthMaterial::create(o), bonn, DirectionSet::from_vectors(views), d.path);
        d.prepare_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    }
    return d;
}

// ---- decoded Bonn ----

PreparedDataset ubo2003(PreparedDataset d, const DataSources& sources) {
    const std::string material = d.spec.at("material").get<std::string>();
    const fs::path source = sources.shared_data / "ubo2003-pca" / material;
    std::string args, tag;
    if (d.spec.contains("crop")) {
        const auto w = window_of(d.spec, "crop");
        args += cat(" --crop ", w[0], " ", w[1], " ", w[2], " ", w[3]);
        tag += cat("-crop", w[0], "-", w[1], "-", w[2], "-", w[3]);
        d.description = cat("decoded Bonn ", material, ", ", w[2], "x", w[3], " window at (", w[0], ", ", w[1], ") of 256x256, full resolution");
    }
    if (d.spec.contains("size")) {
        const auto n = d.spec.at("size").get<uint32_t>();
        args += cat(" --size ", n);
        tag += cat("-size", n);
        d.description = cat("decoded Bonn ", material, ", whole 256x256 texture box-filtered to ", n, "x", n);
    }
    require(!args.empty(), d.name, ": an ubo2003 dataset needs \"crop\" or \"size\" (a full-size decode is 600 MB)");
    d.description += ", 81 x 81 pairs, 8-bit stored values";
    d.path = sources.cache / ("ubo2003-" + material + tag);
    if (fs::exists(d.path)) return d;
    if (!fs::exists(source / "meta.json")) {
        d.unavailable = cat("the shared data ", source.string(), " is absent (set BTF_SHARED_DATA or --shared-data)");
        return d;
    }
    if (!fs::exists(sources.decoder)) {
        d.unavailable = cat("the shared decoder ", sources.decoder.string(), " is absent");
        return d;
    }
    const auto t0 = Clock::now();
    fs::path tmp = staging_dir(d.path);
    fs::remove(tmp);  // the decoder makes its own output folder
    const std::string command = quoted(sources.python) + " " + quoted(sources.decoder.string()) + " " + quoted(source.string()) +
                                args + " --out " + quoted(tmp.string()) + " > " + quoted(tmp.string() + ".log") + " 2>&1";
    std::fprintf(stderr, "btf-bench: decoding %s (%s)\n", material.c_str(), args.c_str() + 1);
    const int rc = std::system(command.c_str());
    std::error_code ec;
    if (rc != 0) {
        fs::remove_all(tmp, ec);
        fail("the decoder failed (exit ", rc, "; log ", tmp.string(), ".log): ", command);
    }
    fs::remove(tmp.string() + ".log", ec);
    commit_dir(tmp, d.path);
    d.prepare_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return d;
}

// ---- manifests of float images ----

struct ManifestSample {
    Vec3 light, view;
    Image image;
    Vec3 intensity{1.0};
};

void write_manifest_dataset(const fs::path& target, const std::string& name, const std::string& description,
                            const std::vector<ManifestSample>& samples) {
    const fs::path tmp = staging_dir(target);
    nlohmann::json list = nlohmann::json::array();
    for (std::size_t i = 0; i < samples.size(); ++i) {
        char file[32];
        std::snprintf(file, sizeof file, "%05zu.exr", i);
        write_image(tmp / file, samples[i].image, PixelFormat::float32);
        const ManifestSample& s = samples[i];
        nlohmann::json entry = {{"image", file}, {"light", {s.light.x, s.light.y, s.light.z}}, {"view", {s.view.x, s.view.y, s.view.z}}};
        if (s.intensity != Vec3(1.0)) entry["intensity"] = {s.intensity.x, s.intensity.y, s.intensity.z};
        list.push_back(entry);
    }
    write_text(tmp / "manifest.json",
               nlohmann::json{{"format", "btf-manifest"}, {"version", 1}, {"name", name}, {"description", description}, {"samples", list}}
                   .dump(1));
    commit_dir(tmp, target);
}

PreparedDataset diligent_ball(PreparedDataset d, const DataSources& sources) {
    const fs::path ball = sources.shared_data / "diligent-ball";
    std::vector<uint32_t> w = d.spec.contains("crop") ? window_of(d.spec, "crop") : std::vector<uint32_t>{0, 0, 142, 142};
    d.path = sources.cache / cat("diligent-ball-crop", w[0], "-", w[1], "-", w[2], "-", w[3]);
    d.description = cat("DiLiGenT ball, ", w[2], "x", w[3], " window at (", w[0], ", ", w[1], ") of 142x142, 96 lights x 1 view, 16-bit linear / light intensity");
    if (fs::exists(d.path)) return d;
    if (!fs::exists(ball / "light_directions.txt")) {
        d.unavailable = cat("the shared data ", ball.string(), " is absent (set BTF_SHARED_DATA or --shared-data)");
        return d;
    }
    const auto t0 = Clock::now();
    std::ifstream lights_in(ball / "light_directions.txt"), intensities_in(ball / "light_intensities.txt");
    std::vector<Vec3> lights, intensities;
    for (double x, y, z; lights_in >> x >> y >> z;) lights.emplace_back(x, y, z);
    for (double r, g, b; intensities_in >> r >> g >> b;) intensities.emplace_back(r, g, b);
    require(!lights.empty() && lights.size() == intensities.size(), ball.string(), ": the light files disagree");
    std::vector<ManifestSample> samples;
    for (std::size_t i = 0; i < lights.size(); ++i) {
        char file[16];
        std::snprintf(file, sizeof file, "%03zu.png", i + 1);
        const Image full = read_image_rgb(ball / file);
        require(w[0] + w[2] <= full.width && w[1] + w[3] <= full.height, d.name, ": the crop leaves the ", full.width, "x",
                full.height, " images");
        Image crop(w[2], w[3], 3);
        for (uint32_t y = 0; y < w[3]; ++y)
            for (uint32_t x = 0; x < w[2]; ++x)
                for (uint32_t c = 0; c < 3; ++c) crop.at(x, y, c) = full.at(x + w[0], y + w[1], c);
        samples.push_back({glm::normalize(lights[i]), Vec3(0, 0, 1), std::move(crop), intensities[i]});
    }
    write_manifest_dataset(d.path, d.name, d.description, samples);
    d.prepare_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return d;
}

// ---- stress ----

// value(x, y, c, light, view) of each pattern; directions are unit, z the normal.
double stress_value(const std::string& pattern, uint32_t size, uint32_t x, uint32_t y, uint32_t c, const Vec3& l, const Vec3& v) {
    const double tint[3] = {0.9, 0.6, 0.4};
    const Vec3 h = glm::normalize(l + v);
    if (pattern == "constant") return 0.5;
    if (pattern == "black") return 0.0;
    if (pattern == "saturated") return std::min(1.0, 6.0 * (0.1 + l.z) * tint[c]);  // clipped nearly everywhere
    if (pattern == "bright-texel") return x == size / 2 && y == size / 2 ? 50.0 * (0.2 + 0.8 * l.z) : 0.0;
    if (pattern == "hdr") {  // texels spread over 1e-2 .. 1e2 (a 1e4 range), with a highlight
        const double scale = std::pow(10.0, -2.0 + 4.0 * double(x + y) / double(2 * size - 2));
        return scale * tint[c] * (0.05 + 0.8 * l.z + 2.0 * std::exp(50.0 * (h.z - 1.0)));
    }
    if (pattern == "sharp-specular") {  // a mirror-like lobe far narrower than the direction sampling
        const Vec3 n = glm::normalize(Vec3(0.05 * std::sin(double(x)), 0.05 * std::cos(double(y)), 1.0));
        return 0.1 * tint[c] * l.z + 20.0 * std::exp(2000.0 * (glm::dot(h, n) - 1.0));
    }
    if (pattern == "sparse")
        return 0.2 + 0.5 * l.z * tint[c] + 0.2 * std::sin(0.9 * x + 0.4 * y + c) * v.z + 0.3 * std::exp(20.0 * (h.z - 1.0));
    fail("unknown stress pattern '", pattern, "'");
}

PreparedDataset stress(PreparedDataset d, const DataSources& sources) {
    const std::string pattern = d.spec.at("pattern").get<std::string>();
    bool known = false;
    for (const auto& p : stress_patterns()) known = known || p == pattern;
    require(known, d.name, ": unknown stress pattern '", pattern, "'");
    const uint32_t size = get_or<uint32_t>(d.spec, "size", 8);
    require(size >= 2, d.name, ": size must be at least 2");
    const DirectionSet bonn = DirectionSet::bonn81();
    std::vector<std::pair<Vec3, Vec3>> pairs;  // (light, view)
    if (pattern == "sparse") {  // 6 lights x 4 views: 72 values per texel, fewer than a J = 10, K = 3 model's 153 parameters
        for (std::size_t vi : {0, 20, 45, 70})
            for (std::size_t li : {0, 10, 25, 40, 55, 70}) pairs.emplace_back(bonn[li], bonn[vi]);
    } else {
        for (std::size_t vi = 0; vi < bonn.size(); vi += 4)
            for (std::size_t li = 0; li < bonn.size(); ++li) pairs.emplace_back(bonn[li], bonn[vi]);
    }
    d.path = sources.cache / cat("stress-", pattern, "-", size);
    d.description = cat("stress: ", pattern, ", ", size, "x", size, ", ", pairs.size(), " pairs, float EXR");
    if (fs::exists(d.path)) return d;
    const auto t0 = Clock::now();
    std::vector<ManifestSample> samples;
    for (const auto& [l, v] : pairs) {
        Image image(size, size, 3);
        for (uint32_t y = 0; y < size; ++y)
            for (uint32_t x = 0; x < size; ++x)
                for (uint32_t c = 0; c < 3; ++c) image.at(x, y, c) = float(stress_value(pattern, size, x, y, c, l, v));
        samples.push_back({l, v, std::move(image), Vec3(1.0)});
    }
    write_manifest_dataset(d.path, d.name, d.description, samples);
    d.prepare_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return d;
}

}  // namespace

const std::vector<std::string>& stress_patterns() {
    static const std::vector<std::string> p = {"constant", "black", "saturated", "bright-texel", "hdr", "sharp-specular", "sparse"};
    return p;
}

PreparedDataset prepare_dataset(const std::string& name, const nlohmann::json& spec, const DataSources& sources) {
    PreparedDataset d;
    d.name = name;
    d.spec = spec;
    require(spec.is_object() && spec.contains("kind"), "dataset ", name, ": needs a \"kind\"");
    d.kind = spec.at("kind").get<std::string>();
    fs::create_directories(sources.cache);
    try {
        if (d.kind == "synth") return synth(d, sources);
        if (d.kind == "ubo2003") return ubo2003(d, sources);
        if (d.kind == "diligent-ball") return diligent_ball(d, sources);
        if (d.kind == "stress") return stress(d, sources);
    } catch (const nlohmann::json::exception& e) {
        fail("dataset ", name, ": ", e.what());
    }
    fail("dataset ", name, ": unknown kind '", d.kind, "' (synth, ubo2003, diligent-ball, stress)");
}

}  // namespace btf::bench
