/* The bare reflector: the floor for a process that answers a CAN frame.
 *
 *   hps-reflector IFACE RX_ID TX_ID [SCHED_FIFO_PRIORITY]
 *
 * A raw CAN socket on IFACE that receives only RX_ID (hex, standard 11-bit),
 * a blocking read(2), and a write(2) of the same frame back as TX_ID: no
 * decoding, no control, no timestamps. With a priority the process runs at
 * SCHED_FIFO (and locks its memory), as hpsd does in the HIL. The time from
 * each RX_ID frame to its TX_ID copy on the bus (candump's kernel
 * timestamps, the payload matching) is what hil/bench-vm.sh sets hpsd's
 * reaction time beside. Runs until killed.
 */
#include <errno.h>
#include <linux/can.h>
#include <linux/can/raw.h>
#include <net/if.h>
#include <sched.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <unistd.h>

int main(int argc, char **argv)
{
    if (argc < 4 || argc > 5) {
        fprintf(stderr, "usage: %s IFACE RX_ID TX_ID [SCHED_FIFO_PRIORITY]\n", argv[0]);
        return 2;
    }
    canid_t rx_id = (canid_t)strtoul(argv[2], NULL, 16);
    canid_t tx_id = (canid_t)strtoul(argv[3], NULL, 16);
    if (argc == 5) {
        struct sched_param sp = { .sched_priority = atoi(argv[4]) };
        if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0)
            perror("reflector: sched_setscheduler");
        if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0)
            perror("reflector: mlockall");
    }
    int s = socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (s < 0) {
        perror("reflector: socket");
        return 1;
    }
    struct ifreq ifr;
    memset(&ifr, 0, sizeof ifr);
    strncpy(ifr.ifr_name, argv[1], IFNAMSIZ - 1);
    if (ioctl(s, SIOCGIFINDEX, &ifr) < 0) {
        perror("reflector: SIOCGIFINDEX");
        return 1;
    }
    struct can_filter f = { .can_id = rx_id, .can_mask = CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG };
    if (setsockopt(s, SOL_CAN_RAW, CAN_RAW_FILTER, &f, sizeof f) < 0) {
        perror("reflector: CAN_RAW_FILTER");
        return 1;
    }
    struct sockaddr_can addr = { .can_family = AF_CAN, .can_ifindex = ifr.ifr_ifindex };
    if (bind(s, (struct sockaddr *)&addr, sizeof addr) < 0) {
        perror("reflector: bind");
        return 1;
    }
    struct can_frame frame;
    for (;;) {
        ssize_t n = read(s, &frame, sizeof frame);
        if (n < 0) {
            if (errno == EINTR)
                continue;
            perror("reflector: read");
            return 1;
        }
        if (n != sizeof frame)
            continue;
        frame.can_id = tx_id;
        if (write(s, &frame, sizeof frame) < 0 && errno != ENOBUFS) {
            perror("reflector: write");
            return 1;
        }
    }
}
