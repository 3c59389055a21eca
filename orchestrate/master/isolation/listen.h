/* The worker's listen mode (orchestrate serve): the same FMI calls as over a socket pair, on TCP
 * connections a master opens. Only how the worker gets a connected stream differs; the
 * messages are protocol.h's, served by serve_stream.
 *
 *   worker --listen HOST:PORT --description FILE --resources-uri URI --resources-path PATH
 *          [--token-file FILE] [--once] <binary>
 *
 * --once: end when the first master served has gone.
 *
 * Each connection starts with a hello (protocol.h: HELLO_*): the master's token, compared in
 * constant time with the token file's first line when there is one, and what it wants: the
 * modelDescription.xml (to plan a run) or the FMU served. The reply says accepted or why not,
 * and carries the modelDescription.xml. A served master gets a process of its own (forked from
 * this one, which loaded the binary once but never called it): a fresh FMU instance per
 * master, and a crash or a vanished master ends that process only; this one goes back to
 * listening. While one master is served every other connection is refused with a message.
 * Linux and the like only (the Windows worker connects; it does not listen). */
#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/wait.h>
#include <time.h>

/* how long a connection may take to say hello, and a refused one to read why */
#define HELLO_LIMIT_MS 5000
/* a new connection while the served master's process is ending (it freed its instance) waits this long */
#define ENDING_GRACE_MS 2000

static char *whole_file(const char *path, size_t *size) {
    FILE *file = fopen(path, "rb");
    if (!file) return NULL;
    Buffer b = {0};
    char block[65536];
    size_t n;
    while ((n = fread(block, 1, sizeof block, file)) > 0) put(&b, block, n);
    fclose(file);
    put(&b, "", 1);
    *size = b.size ? b.size - 1 : 0;
    return (char *)b.data;
}

/* Equal texts, in a time that depends on the length of ``given`` only (not on where they differ). */
static int same_secret(const char *given, const char *expected) {
    size_t n = strlen(given), m = strlen(expected);
    unsigned char differ = (unsigned char)(n != m);
    for (size_t i = 0; i < n; i++) differ |= (unsigned char)(given[i] ^ expected[m ? i % m : 0]);
    return m > 0 && differ == 0;
}

static void say(const char *format, const char *a, const char *b) {
    time_t now = time(NULL);
    char stamp[32];
    strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", gmtime(&now));
    printf("%s ", stamp);
    printf(format, a, b);
    printf("\n");
    fflush(stdout);
}

static void answer_hello(Channel *c, int accepted, const char *message, const char *description, size_t size) {
    Buffer reply = {0};
    put_u32(&reply, (uint32_t)accepted);
    put_text(&reply, message);
    put_u64(&reply, accepted ? size : 0);
    if (accepted) put(&reply, description, size);
    channel_send(c, &reply);
    buffer_free(&reply);
}

static int listening_socket(const char *address, char *bound, size_t room) {
    char host[256];
    const char *colon = strrchr(address, ':');
    if (!colon || colon - address >= (long)sizeof host) return -1;
    size_t n = (size_t)(colon - address);
    if (n >= 2 && address[0] == '[' && address[n - 1] == ']') { /* [::1]:PORT */
        address++;
        n -= 2;
    }
    memcpy(host, address, n);
    host[n] = 0;
    struct addrinfo hints = {0}, *found = NULL;
    hints.ai_family = AF_UNSPEC;
    hints.ai_socktype = SOCK_STREAM;
    hints.ai_flags = AI_PASSIVE | AI_NUMERICSERV;
    if (getaddrinfo(host[0] ? host : NULL, colon + 1, &hints, &found) || !found) return -1;
    int fd = socket(found->ai_family, SOCK_STREAM | SOCK_CLOEXEC, 0);
    int on = 1;
    setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &on, sizeof on);
    if (fd < 0 || bind(fd, found->ai_addr, found->ai_addrlen) || listen(fd, 4)) {
        freeaddrinfo(found);
        if (fd >= 0) close(fd);
        return -1;
    }
    freeaddrinfo(found);
    struct sockaddr_storage at;
    socklen_t size = sizeof at;
    char name[INET6_ADDRSTRLEN] = "?";
    getsockname(fd, (struct sockaddr *)&at, &size);
    int port = 0;
    if (at.ss_family == AF_INET6) {
        inet_ntop(AF_INET6, &((struct sockaddr_in6 *)&at)->sin6_addr, name, sizeof name);
        port = ntohs(((struct sockaddr_in6 *)&at)->sin6_port);
        snprintf(bound, room, "[%s]:%d", name, port);
    } else {
        inet_ntop(AF_INET, &((struct sockaddr_in *)&at)->sin_addr, name, sizeof name);
        port = ntohs(((struct sockaddr_in *)&at)->sin_port);
        snprintf(bound, room, "%s:%d", name, port);
    }
    return fd;
}

static void peer_name(int fd, char *name, size_t room) {
    struct sockaddr_storage at;
    socklen_t size = sizeof at;
    char host[INET6_ADDRSTRLEN] = "?";
    if (getpeername(fd, (struct sockaddr *)&at, &size)) { snprintf(name, room, "?"); return; }
    if (at.ss_family == AF_INET6) {
        inet_ntop(AF_INET6, &((struct sockaddr_in6 *)&at)->sin6_addr, host, sizeof host);
        snprintf(name, room, "[%s]:%d", host, ntohs(((struct sockaddr_in6 *)&at)->sin6_port));
    } else {
        inet_ntop(AF_INET, &((struct sockaddr_in *)&at)->sin_addr, host, sizeof host);
        snprintf(name, room, "%s:%d", host, ntohs(((struct sockaddr_in *)&at)->sin_port));
    }
}

/* A served master that goes silent without closing (its machine gone) is noticed by TCP's
 * keepalive within about half a minute, and its process ends. */
static void keep_alive(int fd) {
    int on = 1, idle = 10, interval = 5, count = 3;
    setsockopt(fd, SOL_SOCKET, SO_KEEPALIVE, &on, sizeof on);
#ifdef TCP_KEEPIDLE
    setsockopt(fd, IPPROTO_TCP, TCP_KEEPIDLE, &idle, sizeof idle);
    setsockopt(fd, IPPROTO_TCP, TCP_KEEPINTVL, &interval, sizeof interval);
    setsockopt(fd, IPPROTO_TCP, TCP_KEEPCNT, &count, sizeof count);
#endif
    (void)idle; (void)interval; (void)count;
    setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &on, sizeof on);
}

/* Whether the served master's process (``*served``) has ended, waiting up to ``ms``; reaped then. */
static int served_ended(pid_t *served, const char *master, long ms) {
    for (long waited = 0; *served > 0; waited += 10) {
        int status;
        if (waitpid(*served, &status, WNOHANG) == *served) {
            if (WIFSIGNALED(status))
                say("the FMU served to %s ended by signal %s; listening again", master,
                    strsignal(WTERMSIG(status)));
            else
                say("master %s is gone%s; listening again", master, "");
            *served = 0;
            break;
        }
        if (waited >= ms) return 0;
        struct timespec pause = {0, 10000000};
        nanosleep(&pause, NULL);
    }
    return 1;
}

static const char *option(int argc, char **argv, const char *name) {
    for (int i = 1; i + 1 < argc; i++)
        if (!strcmp(argv[i], name)) return argv[i + 1];
    return NULL;
}

static int listen_main(int argc, char **argv) {
    const char *address = option(argc, argv, "--listen"), *described = option(argc, argv, "--description");
    const char *token_file = option(argc, argv, "--token-file"), *binary = argv[argc - 1];
    served_resources_uri = option(argc, argv, "--resources-uri");
    served_resources_path = option(argc, argv, "--resources-path");
    int once = 0;
    for (int i = 1; i < argc - 1; i++) once |= !strcmp(argv[i], "--once");
    if (!address || !described) {
        fprintf(stderr, "usage: %s --listen HOST:PORT --description FILE [--resources-uri URI] "
                        "[--resources-path PATH] [--token-file FILE] [--once] <FMU binary>\n", argv[0]);
        return 2;
    }
    signal(SIGPIPE, SIG_IGN);
#ifdef __linux__
    prctl(PR_SET_PDEATHSIG, SIGKILL); /* orchestrate serve, which started this, is gone */
#endif
    size_t description_size = 0, token_size = 0;
    char *description = whole_file(described, &description_size), *token = NULL;
    if (!description) { fprintf(stderr, "cannot read %s\n", described); return 2; }
    if (token_file) {
        token = whole_file(token_file, &token_size);
        if (token) { /* its first line, without the spaces around it (as the master reads it) */
            token[strcspn(token, "\r\n")] = 0;
            size_t end = strlen(token), start = strspn(token, " \t");
            while (end > start && (token[end - 1] == ' ' || token[end - 1] == '\t')) end--;
            memmove(token, token + start, end - start);
            token[end - start] = 0;
        }
        if (!token || !token[0]) { fprintf(stderr, "the token file %s is empty or unreadable\n", token_file); return 2; }
    }
    if (!load(binary)) return UNLOADABLE;
    char bound[300];
    int listening = listening_socket(address, bound, sizeof bound);
    if (listening < 0) {
        fprintf(stderr, "cannot listen on %s: %s\n", address, strerror(errno));
        return 2;
    }
    say("serving on %s%s", bound, token ? " (a token is required)" : "");
    pid_t served = 0;
    char master[300] = "";
    for (;;) {
        struct pollfd ready = {listening, POLLIN, 0};
        int polled = poll(&ready, 1, served > 0 ? 200 : -1);
        int had = served > 0;
        served_ended(&served, master, 0);
        if (once && had && served == 0) return 0;
        if (polled <= 0) continue;
        int fd = accept4(listening, NULL, NULL, SOCK_CLOEXEC);
        if (fd < 0) continue;
        char peer[300];
        peer_name(fd, peer, sizeof peer);
        Channel channel = {0};
        channel.fd = fd;
        channel_timeout(&channel, HELLO_LIMIT_MS);
        struct timeval limit = {HELLO_LIMIT_MS / 1000, 0};
        setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &limit, sizeof limit);
        Buffer hello = {0};
        int got = channel_receive(&channel, &hello);
        const char *magic = got ? NULL : take_text(&hello);
        uint32_t version = take_u32(&hello), purpose = take_u32(&hello);
        const char *given = take_text(&hello);
        const char *refused = NULL;
        if (!magic || strcmp(magic, HELLO_MAGIC) || hello.short_read)
            refused = "not an orchestrate master's hello";
        else if (version != HELLO_VERSION)
            refused = "another version of the remote protocol";
        else if (token && !same_secret(given ? given : "", token))
            refused = given ? "wrong token" : "this server requires a token (--remote-token-file)";
        else if (!served_ended(&served, master, ENDING_GRACE_MS))
            refused = "busy: this server serves another master";
        if (refused || purpose != HELLO_SERVE) {
            if (got == CHANNEL_OK) answer_hello(&channel, !refused, refused ? refused : "ok", description, description_size);
            if (refused) say("refused %s: %s", peer, refused);
            buffer_free(&hello);
            buffer_free(&channel.ahead);
            close(fd);
            continue;
        }
        buffer_free(&hello);
        fflush(stdout);
        pid_t child = fork();
        if (child == 0) {
            close(listening);
#ifdef __linux__
            prctl(PR_SET_PDEATHSIG, SIGKILL);
#endif
            signal(SIGINT, SIG_IGN);
            struct timeval none = {0, 0};
            setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &none, sizeof none);
            setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &none, sizeof none);
            keep_alive(fd);
            answer_hello(&channel, 1, "ok", description, description_size);
            _exit(serve_stream(&channel));
        }
        buffer_free(&channel.ahead);
        close(fd);
        if (child < 0) { say("cannot serve %s: %s", peer, strerror(errno)); continue; }
        served = child;
        snprintf(master, sizeof master, "%s", peer);
        say("serving master %s%s", master, "");
    }
}
