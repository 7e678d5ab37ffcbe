:- module(kb_rulebase,
          [ load_rules_file/2,      % +File, +Origin
            add_rules_text/3,       % +Text, +Origin, -Ids
            add_rules_text/4,       % +Text, +Origin, -Ids, -Error
            remove_rules/1,         % +Id
            rule_record/5,          % ?Id, ?Kind, ?Name, ?Origin, ?Time
            rule_kind/2,            % +Clause, -Kind
            error_text/2,           % +Error, -Text:string
            recovery_rule_in_order/3 % -Name, -Rule, -VarNames
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(apply), [maplist/2, maplist/3, exclude/3]).
:- use_module(library(lists), [member/2]).
:- use_module(library(error), [domain_error/2]).
:- use_module(rules, []).
:- use_module(sandbox, [safe_clause/1]).

:- dynamic rule_record/5,            % Id, Kind, Name, Origin, Time
           rule_clause/2,            % Id, ClauseRef
           next_rule_id/1.

/** <module> Reading rules into the knowledge base

Every piece of knowledge, the default rules of default_rules.pl and the
rules users add at run time alike, comes in through here: read as Prolog
terms with the operators of kb_ops, checked for its kind and shape, and
asserted into module kb_rules, where the reasoning finds it. Each clause
gets a record: its id, kind, name, origin and the time it was added.

    ?- add_rules_text("recovery_rule(wait, to_obtain [x] when [] do []).",
                      user, Ids, Error).
    Ids = [r57], Error = none.

Recovery and sensor rules keep the names their author gave the variables
(recovery_rule/3 and sensor_rule/3 in kb_rules), so that a proof can say
`P = xyz(0.55, -0.04, 0.025)` rather than `_123 = ...`.
*/

%!  rule_kind(+Clause, -Kind) is semidet.
%
%   Kind is the kind of knowledge Clause (a term as read) adds.
rule_kind((Head :- _), Kind) :- !,
    head_kind(Head, Kind).
rule_kind(Head, Kind) :-
    head_kind(Head, Kind).

head_kind(Head, Kind) :-
    callable(Head),
    functor(Head, Name, Arity),
    kind(Name, Arity, Kind).

kind(instruction, 2, instruction).
kind(prec, 2, precondition).
kind(post, 2, postcondition).
kind(anticipated, 1, anticipation).
kind(sensed_attribute, 1, sensed_attribute).
kind(watched_during, 1, watched_during).
kind(tolerance, 2, tolerance).
kind(robot_command, 2, robot_command).
kind(sensor_rule, 2, sensor_rule).
kind(recovery_rule, 2, recovery_rule).
kind(knowing_that, 1, knowing_that).
kind(compound_action, 2, compound_action).

%!  load_rules_file(+File, +Origin) is det.
%
%   Adds every clause of File.
%
%   @error syntax_error or domain_error(rule, Clause) on the first bad clause.
load_rules_file(File, Origin) :-
    setup_call_cleanup(
        open(File, read, In),
        read_clauses(In, Clauses),
        close(In)),
    maplist(add_clause(Origin), Clauses, _).

%!  add_rules_text(+Text, +Origin, -Ids:list) is det.
%
%   Adds the clauses in Text, all or none. Clause bodies from any Origin
%   but `builtin` must be safe (kb_sandbox:safe_clause/1).
%
%   @error syntax_error (with the stream position), domain_error(rule, C)
%   for a clause of no known kind or a bad shape, permission_error(call,
%   sandboxed, Goal) for an unsafe body.
add_rules_text(Text, Origin, Ids) :-
    setup_call_cleanup(
        open_string(Text, In),
        read_clauses(In, Clauses),
        close(In)),
    (   Clauses == []
    ->  domain_error(rule_text, "no clauses")
    ;   true
    ),
    maplist(check_clause, Clauses),
    (   Origin == builtin
    ->  true
    ;   forall(member(clause(T, _), Clauses), safe_clause(T))
    ),
    maplist(add_clause(Origin), Clauses, Ids).

%!  add_rules_text(+Text, +Origin, -Ids:list, -Error) is det.
%
%   As add_rules_text/3, but Error is `none` or error(Kind, Message):
%   Kind `syntax`, `unsafe` or `invalid`, Message naming what is wrong and
%   where (line and column for syntax errors, the goal for an unsafe body).
add_rules_text(Text, Origin, Ids, Error) :-
    catch(( add_rules_text(Text, Origin, Ids), Error = none ),
          E,
          ( Ids = [], error_kind(E, Kind), error_text(E, Message),
            Error = error(Kind, Message) )).

error_kind(error(syntax_error(_), _), syntax) :- !.
error_kind(error(permission_error(call, sandboxed, _), _), unsafe) :- !.
error_kind(error(_, Context), unsafe) :-              % e.g. call(G) with G unknown
    nonvar(Context), Context = sandbox(_, _), !.
error_kind(_, invalid).

read_clauses(In, Clauses) :-
    read_term(In, T, [variable_names(VNs), syntax_errors(error), module(kb_ops)]),
    (   T == end_of_file
    ->  Clauses = []
    ;   Clauses = [clause(T, VNs)|Rest],
        read_clauses(In, Rest)
    ).

check_clause(clause(T, _)) :-
    (   rule_kind(T, Kind)
    ->  check_shape(Kind, T)
    ;   domain_error(rule, T)
    ).

check_shape(recovery_rule, T) :- !,
    (   T = recovery_rule(Name, to_obtain G when S do R),
        atom(Name), is_list(G), is_list(S), is_list(R)
    ->  true
    ;   domain_error(recovery_rule_shape, T)
    ).
check_shape(sensor_rule, T) :- !,
    (   T = sensor_rule(Name, if D then _), atom(Name), is_list(D)
    ->  true
    ;   domain_error(sensor_rule_shape, T)
    ).
check_shape(_, _).

add_clause(Origin, clause(T, VNs), Id) :-
    check_clause(clause(T, VNs)),
    rule_kind(T, Kind),
    stored_clause(T, VNs, Stored, Name),
    assertz(kb_rules:Stored, Ref),
    new_id(Id),
    get_time(Now),
    assertz(rule_record(Id, Kind, Name, Origin, Now)),
    assertz(rule_clause(Id, Ref)).

stored_clause(recovery_rule(Name, Rule), VNs, recovery_rule(Name, Rule, VNs), Name) :- !.
stored_clause(sensor_rule(Name, Rule), VNs, sensor_rule(Name, Rule, VNs), Name) :- !.
stored_clause(T, _, T, Name) :-
    (   T = (Head :- _) -> true ; Head = T ),
    functor(Head, F, _),
    arg(1, Head, First),
    (   callable(First)
    ->  functor(First, FN, FA),
        format(atom(Name), "~w ~w/~w", [F, FN, FA])
    ;   format(atom(Name), "~w ~q", [F, First])
    ).

new_id(Id) :-
    with_mutex(kb_rulebase,
               ( ( retract(next_rule_id(N)) -> true ; N = 1 ),
                 N1 is N + 1,
                 assertz(next_rule_id(N1)) )),
    format(atom(Id), "r~d", [N]).

%!  remove_rules(+Id) is semidet.
%
%   Removes the added clause recorded as Id; fails if there is none (the
%   built-in knowledge cannot be removed).
remove_rules(Id) :-
    rule_record(Id, _, _, Origin, _),
    Origin \== builtin,
    retract(rule_record(Id, _, _, _, _)),
    forall(retract(rule_clause(Id, Ref)), erase(Ref)).

%!  error_text(+Error, -Text:string) is det.
%
%   Error as a message for the person who wrote the text: syntax errors
%   as `line L, column C: syntax error: ...`, others as SWI-Prolog prints
%   them. (An error term with unbound variables cannot cross janus, so
%   errors are always turned into text on this side.)
error_text(error(syntax_error(What), stream(_, Line, LinePos, _)), Text) :- !,
    Column is LinePos + 1,
    syntax_message(What, Message),
    format(string(Text), "line ~d, column ~d: syntax error: ~w", [Line, Column, Message]).
error_text(error(syntax_error(What), string(_, CharNo)), Text) :- !,
    Column is CharNo + 1,
    syntax_message(What, Message),
    format(string(Text), "column ~d: syntax error: ~w", [Column, Message]).
error_text(error(domain_error(rule, Clause), _), Text) :- !,
    format(string(Text), "~W is not a rule of a known kind (instruction, prec, post, sensor_rule, recovery_rule, knowing_that, anticipated, compound_action, ...)",
           [Clause, [quoted(true), max_depth(6)]]).
error_text(error(permission_error(call, sandboxed, Goal), _), Text) :- !,
    format(string(Text), "unsafe goal refused: ~W (rules may only read the models and the knowledge base)",
           [Goal, [quoted(true), max_depth(6)]]).
error_text(error(instantiation_error, Context), Text) :-
    nonvar(Context), Context = sandbox(_, [Goal|_]), !,
    format(string(Text), "unsafe goal refused: ~W calls a goal that cannot be known before it runs",
           [Goal, [quoted(true), max_depth(6)]]).
error_text(error(resource_error(inferences), context(_, N)), Text) :- !,
    format(string(Text), "cut off after ~D inferences (max_inferences_per_call): a rule that loops?", [N]).
error_text(error(resource_error(time), context(_, S)), Text) :- !,
    format(string(Text), "cut off after ~w s (max_seconds_per_call): a rule that loops?", [S]).
error_text(E, Text) :-
    catch(( '$messages':translate_message(E, Lines, []),
            with_output_to(string(S0), print_message_lines(current_output, '', Lines)),
            split_string(S0, " \n\t", " \n\t", Words0),
            exclude(==(""), Words0, Words),
            atomic_list_concat(Words, ' ', A),
            atom_string(A, Text) ),
          _, fail), !.
error_text(E, Text) :-
    format(string(Text), "~q", [E]).

syntax_message(What, Message) :-
    atom(What), !,
    atomic_list_concat(Words, '_', What),
    atomic_list_concat(Words, ' ', Message).
syntax_message(What, Message) :-
    format(string(Message), "~w", [What]).

%!  recovery_rule_in_order(-Name, -Rule, -VarNames) is nondet.
%
%   The recovery rules in the order recovery tries them: rules users
%   added first, oldest first (so that a rule added for a situation the
%   built-in rules also cover is the one used), then the built-in rules
%   in the order of default_rules.pl.
recovery_rule_in_order(Name, Rule, VNs) :-
    (   rule_record(Id, recovery_rule, _, Origin, _), Origin \== builtin
    ;   rule_record(Id, recovery_rule, _, builtin, _)
    ),
    rule_clause(Id, Ref),
    clause(kb_rules:recovery_rule(Name, Rule, VNs), true, Ref).
