#include "ubo2014_writer.h"

#include <cmath>
#include <cstring>
#include <fstream>
#include <random>
#include <stdexcept>

#include <Imath/half.h>

namespace btf::test {
namespace {

class Bytes {
public:
    void mark(const std::string& field) { fields.emplace_back(field, data.size()); }
    template <class T>
    void put(const T& value) {
        const auto* p = reinterpret_cast<const char*>(&value);
        data.append(p, sizeof(T));
    }
    void text(const std::string& s, std::size_t fixed = 0) {
        data += s;
        if (fixed > s.size()) data.append(fixed - s.size(), '\0');
    }
    // Stores `value` as the scalar type and returns what it became.
    double scalar(double value, unsigned bytes) {
        if (bytes == 2) {
            const Imath::half h(static_cast<float>(value));
            put(h.bits());
            return double(float(h));
        }
        if (bytes == 4) {
            const auto f = static_cast<float>(value);
            put(f);
            return double(f);
        }
        put(value);
        return value;
    }
    std::string data;
    std::vector<std::pair<std::string, uint64_t>> fields;
};

bool is_log_model(int model) { return model == 9 || model == 10 || model == 11 || model == 12; }

}  // namespace

Ubo2014Spec with_default_directions(Ubo2014Spec spec) {
    const float d = float(M_PI / 180);
    if (spec.lights.empty()) spec.lights = {{0.0f, 0.0f}, {30 * d, 90 * d}, {60 * d, 270 * d}};
    if (spec.views.empty()) spec.views = {{15 * d, 0.0f}, {45 * d, 135 * d}, {75 * d, 200 * d}};
    return spec;
}

Ubo2014Written write_ubo2014(const Ubo2014Spec& given, const std::filesystem::path& file) {
    const Ubo2014Spec spec = with_default_directions(given);
    const bool dfmf = spec.signature.starts_with("DFMF");
    const bool extended = spec.signature.find('E') != std::string::npos;
    const std::size_t nl = spec.lights.size(), nv = spec.views.size(), texels = std::size_t{spec.width} * spec.height;
    std::mt19937_64 rng(spec.seed);
    std::uniform_real_distribution<double> small(-0.08, 0.08);
    Ubo2014Written w;
    Bytes b;

    b.text("!" + spec.signature);
    b.mark("meta block size");
    std::string meta;
    {
        Bytes m;
        m.put(spec.meta_version);
        m.text("test setup", 80), m.text("test sensor", 80), m.text("test light", 80);
        m.put(100.0f), m.put(1.0f), m.put(1.0f), m.put(1.0f);
        if (spec.meta_version > 1) m.put(uint32_t{spec.cosine_in_file});
        if (spec.meta_version > 2) {
            const std::string xml = "<btf/>";
            m.put(uint32_t(xml.size())), m.text(xml);
        }
        if (spec.meta_version > 3) {
            m.put(uint32_t(spec.channel_names.size()));
            for (const std::string& n : spec.channel_names) m.put(uint32_t(n.size())), m.text(n);
        }
        meta = m.data;
    }
    b.put(uint32_t(4 + meta.size()));
    b.text(meta);
    b.mark("view count");
    b.put(uint32_t(nv));
    for (std::size_t v = 0; v < nv; ++v) {
        b.mark("view " + std::to_string(v) + " theta");
        b.put(spec.views[v].first), b.put(spec.views[v].second);
        b.mark("view " + std::to_string(v) + " light count");
        b.put(uint32_t(nl));
        for (std::size_t l = 0; l < nl; ++l) b.put(spec.lights[l].first), b.put(spec.lights[l].second);
    }
    b.mark("width");
    b.put(spec.width), b.put(spec.height);
    if (spec.signature.back() == 'R') {
        b.mark("rotation count");
        b.put(spec.rotations);
        for (uint32_t r = 0; r < spec.rotations * 9; ++r) b.put(r % 4 == 0 ? 1.0f : 0.0f);
    }

    // One factor: its header fields are written by the caller; here S, then the two matrices. The
    // first component carries the level (a positive value, or the logarithm of one), the others
    // small variations.
    auto factor = [&](const std::string& name, uint32_t k, uint64_t angular_rows, double level) {
        std::vector<double> a(angular_rows * k), s(texels * k);
        for (std::size_t r = 0; r < angular_rows; ++r)
            for (uint32_t c = 0; c < k; ++c) a[r * k + c] = c == 0 ? 1.0 + small(rng) : small(rng) * 3;
        for (std::size_t t = 0; t < texels; ++t)
            for (uint32_t c = 0; c < k; ++c) s[t * k + c] = c == 0 ? level + small(rng) : small(rng);
        b.mark(name + " singular values");
        for (uint32_t c = 0; c < k; ++c) b.scalar(1.0, spec.scalar_bytes);
        auto store = [&](std::vector<double>& m, const std::string& what) {
            b.mark(name + " " + what);
            for (double& x : m) x = b.scalar(x, spec.scalar_bytes);
        };
        if (dfmf && spec.spatial_first) store(s, "U"), store(a, "SxV");
        else store(a, "U"), store(s, "SxV");
        w.angular.push_back(std::move(a));
        w.spatial.push_back(std::move(s));
        w.components.push_back(k);
    };

    if (dfmf) {
        uint32_t k_max = 0;
        for (uint32_t k : spec.components) k_max = std::max(k_max, k);
        b.mark("DFMF component count");
        b.put(k_max);
        b.mark("DFMF colour model");
        b.put(int32_t{spec.colour_model});
        for (float m : spec.colour_mean) b.put(m);
        for (float m : spec.colour_matrix) b.put(m);
        const bool log = is_log_model(spec.colour_model);
        for (std::size_t c = 0; c < 3; ++c) {
            const std::string name = "channel " + std::to_string(c);
            const uint32_t k = spec.components.at(c);
            b.mark(name + " scalar size");
            b.put(uint8_t(spec.scalar_bytes));
            b.mark(name + " component count");
            b.put(k);
            b.mark(name + " rows");
            const uint32_t angular_rows = uint32_t(nl * nv);
            if (spec.spatial_first) b.put(uint32_t(texels)), b.put(angular_rows);
            else b.put(angular_rows), b.put(uint32_t(texels));
            // Luminance-like first channel, chrominance-like others (or log RGB for model 12).
            const double level = spec.colour_model == 12 ? std::log(0.3 + 0.1 * double(c))
                                 : log && c == 0         ? std::log(0.4)
                                 : c == 0 || spec.colour_model == 0 || spec.colour_model == 3 ? 0.4 + 0.1 * double(c)
                                                                                              : 0.02;
            factor(name, k, angular_rows, level);
        }
    } else {
        if (extended) {
            b.mark("FMF extended header version");
            b.put(spec.fmf_header_version);
            if (spec.fmf_header_version >= 1) b.mark("FMF range reduction"), b.put(uint32_t{spec.log_values});
            if (spec.fmf_header_version >= 2) {
                b.mark("FMF height map width");
                b.put(spec.height_map_width), b.put(spec.height_map_height);
                for (uint32_t i = 0; i < spec.height_map_width * spec.height_map_height; ++i) b.put(uint16_t(i));
            }
        }
        const uint32_t k = spec.components.at(0);
        b.mark("FMF component count");
        b.put(k);
        b.mark("FMF scalar size");
        b.put(uint8_t(spec.scalar_bytes));
        b.mark("FMF component count (repeated)");
        b.put(k);
        b.mark("FMF rows");
        b.put(uint32_t(nl * nv * 3)), b.put(uint32_t(texels));
        factor("FMF", k, nl * nv * 3, spec.log_values ? std::log(0.35) : 0.35);
    }
    w.fields = std::move(b.fields);
    w.bytes = b.data.size();
    std::ofstream out(file, std::ios::binary | std::ios::trunc);
    out.write(b.data.data(), std::streamsize(b.data.size()));
    if (!out.good()) throw std::runtime_error("cannot write " + file.string());
    return w;
}

std::vector<double> ubo2014_expected_image(const Ubo2014Spec& given, const Ubo2014Written& w, std::size_t sample) {
    const Ubo2014Spec spec = with_default_directions(given);
    const bool dfmf = spec.signature.starts_with("DFMF");
    const std::size_t nl = spec.lights.size(), texels = std::size_t{spec.width} * spec.height;
    const double eps = 1e-5;
    // btflib's undecorrelate.m matrices, applied as rgb = M * values.
    const double yuv[9] = {1, 0, 1.13983, 1, -0.39465, -0.5806, 1, 2.03211, 0};
    const double ycocg[9] = {1, 1, -1, 1, 0, 1, 1, -1, -1};
    auto apply = [](const double* m, const double* v, double* out) {
        for (int i = 0; i < 3; ++i) out[i] = m[3 * i] * v[0] + m[3 * i + 1] * v[1] + m[3 * i + 2] * v[2];
    };
    std::vector<double> image(texels * 3);
    const double cosine = spec.cosine_in_file ? 1.0 : std::cos(double(spec.lights[sample % nl].first));
    for (std::size_t t = 0; t < texels; ++t) {
        double v[3];
        for (std::size_t c = 0; c < 3; ++c) {
            const std::size_t f = dfmf ? c : 0, row = dfmf ? sample : sample * 3 + c, k = w.components[f];
            double sum = 0;
            for (std::size_t i = 0; i < k; ++i) sum += w.angular[f][row * k + i] * w.spatial[f][t * k + i];
            v[c] = sum;
        }
        double rgb[3] = {v[0], v[1], v[2]};
        switch (dfmf ? spec.colour_model : 0) {
        case 0: break;
        case 1: apply(yuv, v, rgb); break;
        case 3:
            for (int j = 0; j < 3; ++j)
                rgb[j] = v[0] * double(spec.colour_matrix[std::size_t(j)]) + v[1] * double(spec.colour_matrix[std::size_t(3 + j)]) +
                         v[2] * double(spec.colour_matrix[std::size_t(6 + j)]) + double(spec.colour_mean[std::size_t(j)]);
            break;
        case 4: apply(ycocg, v, rgb); break;
        case 9: {
            const double y[3] = {std::exp(v[0]) - eps, v[1], v[2]};
            apply(yuv, y, rgb);
            break;
        }
        case 10: {
            const double y[3] = {std::exp(v[0]) - eps, (v[1] < 0 ? -1 : 1) * std::exp(std::abs(v[1]) + std::log(eps)),
                                 (v[2] < 0 ? -1 : 1) * std::exp(std::abs(v[2]) + std::log(eps))};
            apply(yuv, y, rgb);
            break;
        }
        case 11: {
            const double y0 = std::exp(v[0]) - eps;
            const double y[3] = {y0, v[1] * (y0 + eps), v[2] * (y0 + eps)};
            apply(yuv, y, rgb);
            break;
        }
        case 12:
            for (int c = 0; c < 3; ++c) rgb[c] = std::exp(v[c]) - eps;
            break;
        default: throw std::runtime_error("no expected values for colour model " + std::to_string(spec.colour_model));
        }
        for (std::size_t c = 0; c < 3; ++c) {
            double value = !dfmf && spec.log_values ? std::exp(rgb[c]) - eps : rgb[c];
            image[t * 3 + c] = value * cosine;
        }
    }
    return image;
}

}  // namespace btf::test
