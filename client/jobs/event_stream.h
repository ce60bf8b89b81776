// A parser of Server-Sent Events (text/event-stream, as the HTML standard defines it), fed the body
// in whatever pieces it arrives: lines end with LF, CR LF or CR; "field: value" lines build an event,
// an empty line ends it; lines that start with ':' are comments (the server's heartbeats); a field
// without a colon has an empty value; "retry" and unknown fields are ignored. btf-server sends
//
//     id: 7
//     event: job
//     data: {"id": "...", "state": "running", ...}
//
// per change of a job (GET /v1/jobs/{id}/events).
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <utility>

namespace btf::client {

struct ServerEvent {
    std::string id;     // the last "id" seen in the stream so far (kept across events, as the standard says)
    std::string type;   // "event", "message" when absent
    std::string data;   // the "data" lines joined by '\n'
};

class EventStreamParser {
public:
    // Called for each complete event with data; returns false to stop (feed then returns false too).
    using Handler = std::function<bool(const ServerEvent&)>;
    explicit EventStreamParser(Handler handler) : handler_(std::move(handler)) {}

    // The next piece of the stream; false when the handler asked to stop.
    bool feed(std::string_view bytes);

private:
    bool consume(std::string_view bytes);  // after the byte order mark
    bool line(std::string_view text);      // one complete line, without its end
    Handler handler_;
    std::string partial_;              // the unfinished line so far
    bool after_cr_ = false;            // the last piece ended with CR: an LF next belongs to it
    bool started_ = false;             // past the place of a byte order mark
    std::string head_;                 // the first bytes, until they show whether they are one
    std::string last_id_, type_, data_;
    bool has_data_ = false;
};

}  // namespace btf::client
