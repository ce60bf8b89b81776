#include "event_stream.h"

namespace btf::client {

bool EventStreamParser::feed(std::string_view bytes) {
    // A byte order mark may open the stream, and may arrive split over pieces.
    static constexpr std::string_view kBom = "\xEF\xBB\xBF";
    if (!started_) {
        head_ += bytes;
        if (head_.size() < kBom.size() && kBom.starts_with(head_)) return true;
        started_ = true;
        const std::string head = std::move(head_);
        return consume(head.starts_with(kBom) ? std::string_view(head).substr(kBom.size()) : std::string_view(head));
    }
    return consume(bytes);
}

bool EventStreamParser::consume(std::string_view bytes) {
    for (const char c : bytes) {
        if (after_cr_) {
            after_cr_ = false;
            if (c == '\n') continue;  // CR LF: the line ended at the CR
        }
        if (c == '\r' || c == '\n') {
            after_cr_ = c == '\r';
            const std::string text = std::move(partial_);
            partial_.clear();
            if (!line(text)) return false;
        } else {
            partial_ += c;
        }
    }
    return true;
}

bool EventStreamParser::line(std::string_view text) {
    if (text.empty()) {  // the event is complete
        if (!has_data_) {
            type_.clear();
            return true;
        }
        ServerEvent event{last_id_, type_.empty() ? "message" : type_, std::move(data_)};
        type_.clear(), data_.clear(), has_data_ = false;
        return handler_(event);
    }
    if (text.front() == ':') return true;  // a comment: the server's heartbeat
    const auto colon = text.find(':');
    const std::string_view field = text.substr(0, colon);
    std::string_view value = colon == std::string_view::npos ? std::string_view() : text.substr(colon + 1);
    if (value.starts_with(' ')) value.remove_prefix(1);
    if (field == "data") {
        if (has_data_) data_ += '\n';
        data_ += value;
        has_data_ = true;
    } else if (field == "event") {
        type_ = value;
    } else if (field == "id") {
        if (value.find('\0') == std::string_view::npos) last_id_ = value;
    }
    return true;
}

}  // namespace btf::client
