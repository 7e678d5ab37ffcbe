:- module(kb_rulebase,
          [ load_rules_file/2,      % +File, +Origin
            add_rules_text/3,       % +Text, +Origin, -Ids
            add_rules_text/5,       % +Text, +Origin, +Version, -Ids, -Error
            remove_origin/3,        % +Origin, +Version, -Error
            remove_rules/1,         % +Id
            rule_record/5,          % ?Id, ?Kind, ?Name, ?Origin, ?Time (kb_rule_store)
            rule_text/2,            % ?Id, ?Text (kb_rule_store)
            rule_kind/2,            % +Clause, -Kind (kb_rule_checks)
            rule_set_version/1,     % -Version
            set_rule_set_version/1, % +Version
            rule_public_id/2,       % +Id, -PublicId (kb_rule_store)
            error_text/2,           % +Error, -Text:string (kb_messages)
            error_rule/2,           % +Error, -Rule:dict (kb_messages)
            recovery_rule_in_order/4,% -Name, -Rule, -VarNames, -Id (kb_recovery_index)
            recovery_rule_for/5,    % +Goals, -Name, -Rule, -VarNames, -Id (kb_recovery_index)
            rule_count/1,           % -N
            instruction_rule/2,     % +Instruction, -Id
            rule_label/3            % +Kind, +Name, -Label (kb_messages)
          ]).
:- use_module(ops, [op(_, _, _)]).
:- use_module(library(apply), [maplist/2, maplist/3]).
:- use_module(library(lists), [member/2]).
:- use_module(library(error), [domain_error/2]).
:- use_module(library(aggregate), [aggregate_all/3]).
:- use_module(library(readutil), [read_file_to_string/3]).
:- use_module(rules, []).
:- use_module(settings, [kb_setting/2]).
:- use_module(sandbox, [checked_body/2, read_user_term/4]).
:- use_module(rule_meter, [user_rule/1]).
:- reexport(rule_store, [rule_record/5, rule_text/2, rule_public_id/2]).
:- use_module(rule_store, [rule_clause/2, rule_key/3]).
:- reexport(rule_checks, [rule_kind/2]).
:- use_module(rule_checks, [check_clause/1, check_knowledge/1]).
:- reexport(messages, [error_text/2, error_rule/2, rule_label/3]).
:- use_module(messages, [error_kind/2, message_text/2]).
:- reexport(recovery_index, [recovery_rule_in_order/4, recovery_rule_for/5]).
:- use_module(recovery_index, [index_recovery_rule/1, forget_recovery_rule/1]).

:- dynamic current_version/1,        % the rule set's version (version/1 is a system predicate)
           clauses_held/2.           % builtin or added, how many clauses there are of them

/** <module> Reading rules into the knowledge base

Every piece of knowledge, the default rules of default_rules.pl and the
rules users add at run time alike, comes in through here: read as Prolog
terms with the operators of kb_ops, checked for its kind and shape
(kb_rule_checks:check_clause/1), its body compiled against the rule
vocabulary (kb_sandbox:checked_body/2), and asserted into module
kb_rules, where the reasoning finds it. Each clause gets a record
(kb_rule_store): its id, kind, name, origin and the time it was added.

A text is added all or none, in one transaction: after its clauses are
in, the knowledge base as a whole must still keep its rules in their
place, or the transaction is undone:

  - names of recovery and sensor rules are unique;
  - what a text defines, only it defines: an instruction's syntax and
    semantics (instruction/2, prec/2, post/2, robot_command/2,
    compound_action/2), a piece of knowledge by name and arity, an
    anticipation, a tolerance, a sensed or watched attribute; and no two
    instructions are written with the same words;
  - a knowing_that head is never a fact a model holds (a sensed fact,
    a sensor rule's conclusion, a postcondition's fact, a reading) nor
    a word of the vocabulary, so knowledge cannot stand in for the
    sensors;
  - every action of a recovery rule (and every step a compound action
    lists) is an instruction, a compound action, or one of compute/1,
    revise/1, resume/1, stop/1;
  - a tolerance names a setting, one per attribute;
  - the sensor rules can be ordered in strata (kb_sensing).

(kb_rule_checks:check_knowledge/1 checks them; kb_messages says what
breaks them; kb_recovery_index indexes the recovery rules that come and
go.) Removing the clauses of a text is one transaction too, checked the same
way. The rule set has a version, set by the caller with every change, so
that a decision can say which rule set it was made with.

    ?- add_rules_text("recovery_rule(wait, to_obtain [x] when [] do []).",
                      user, 1, Ids, Error).
    Ids = [r57], Error = none.

Recovery and sensor rules keep the names their author gave the variables
(recovery_rule/3 and sensor_rule/3 in kb_rules), so that a proof can say
`P = xyz(0.55, -0.04, 0.025)` rather than `_123 = ...`.
*/

%!  rule_set_version(-Version) is det.
rule_set_version(V) :-
    (   current_version(V0) -> V = V0 ; V = 0 ).

%!  set_rule_set_version(+Version) is det.
set_rule_set_version(V) :-
    must_be_version(V),
    transaction(( retractall(current_version(_)), assertz(current_version(V)) )).

must_be_version(V) :-
    (   integer(V), V >= 0 -> true ; domain_error(rule_set_version, V) ).

%!  load_rules_file(+File, +Origin) is det.
%
%   Adds every clause of File, all or none.
%
%   @error syntax_error or the first violated rule of the module doc.
load_rules_file(File, Origin) :-
    read_file_to_string(File, Text, []),
    text_clauses(Text, Clauses),
    rule_set_version(V),
    add_clauses(Clauses, Origin, V, _).

%!  add_rules_text(+Text, +Origin, -Ids:list) is det.
%
%   As add_rules_text/5, keeping the version, raising the error.
add_rules_text(Text, Origin, Ids) :-
    rule_set_version(V),
    text_clauses(Text, Clauses),
    add_clauses(Clauses, Origin, V, Ids).

%!  add_rules_text(+Text, +Origin, +Version, -Ids:list, -Error) is det.
%
%   Adds the clauses in Text, all or none, and sets the rule set's
%   version to Version. Error is `none` or error(Kind, Message): Kind
%   `syntax`, `unsafe` (a goal outside the vocabulary), `clash` (with
%   rules already there) or `invalid`; Message says what and where (line
%   and column for syntax errors, the goal for an unsafe body).
add_rules_text(Text, Origin, Version, Ids, Error) :-
    % errors only: a limit that cuts the call off goes on to kb_sandbox:limited/1
    catch(( must_be_version(Version),
            text_clauses(Text, Clauses),
            add_clauses(Clauses, Origin, Version, Ids0),
            Result = ok(Ids0) ),
          error(Formal, Context),
          ( E = error(Formal, Context), error_kind(E, Kind), error_text(E, Message),
            Result = error(Kind, Message) )),
    (   Result = ok(Ids1) -> Ids = Ids1, Error = none ; Ids = [], Error = Result ).

text_clauses(Text, Clauses) :-
    setup_call_cleanup(
        open_string(Text, In),
        read_clauses(In, Text, Clauses),
        close(In)),
    (   Clauses == []
    ->  domain_error(rule_text, "no clauses")
    ;   true
    ).

% Each clause with its variable names and its text as written.
read_clauses(In, Text, Clauses) :-
    read_user_term(In, T, VNs, Span),
    (   Span == end
    ->  Clauses = []
    ;   Span = Start-End,
        Length is End - Start,
        sub_string(Text, Start, Length, _, Written),
        Clauses = [clause(T, VNs, Written)|Rest],
        read_clauses(In, Text, Rest)
    ).

% All or none: the clauses, the checks of the whole, the version, in one
% transaction (undone on any error, a limit cutting the call off included).
add_clauses(Clauses, Origin, Version, Ids) :-
    room_for(Clauses, Origin),
    transaction(( maplist(add_clause(Origin), Clauses, Ids),
                  length(Ids, Added),
                  count_clauses(Origin, Added),
                  check_knowledge(Ids),
                  maplist(index_recovery_rule, Ids),
                  retractall(current_version(_)),
                  assertz(current_version(Version)) )).

count_clauses(Origin, N) :-
    (   Origin == builtin -> Kind = builtin ; Kind = added ),
    (   retract(clauses_held(Kind, N0)) -> true ; N0 = 0 ),
    N1 is N0 + N,
    assertz(clauses_held(Kind, N1)).

%!  rule_count(-N:integer) is det.
%
%   How many clauses the knowledge base holds, built-in and added.
rule_count(N) :-
    aggregate_all(sum(K), clauses_held(_, K), N).

% The knowledge base holds at most max_added_clauses clauses added by users.
room_for(Clauses, Origin) :-
    (   Origin == builtin
    ->  true
    ;   kb_setting(max_added_clauses, Max),
        (   clauses_held(added, Have) -> true ; Have = 0 ),
        length(Clauses, New),
        (   Have + New > Max
        ->  throw(error(permission_error(add, rule, clauses(New)),
                        clash(max_added_clauses(Have, Max))))
        ;   true
        )
    ).

%!  remove_origin(+Origin, +Version, -Error) is det.
%
%   Removes every clause added from Origin (a user's text), in one
%   transaction, and sets the version. Error is `none`, `not_found`, or
%   error(clash, Message) when rules that stay need what would go (a
%   compound action a recovery rule uses, say).
remove_origin(Origin, Version, Error) :-
    (   Origin == builtin
    ->  Error = not_found
    ;   \+ rule_record(_, _, _, Origin, _)
    ->  Error = not_found
    ;   catch(( transaction(( findall(Id-Kind, rule_record(Id, Kind, _, Origin, _), Gone),
                              forall(member(Id-_, Gone), remove_rules(Id)),
                              length(Gone, Removed),
                              Fewer is -Removed,
                              count_clauses(Origin, Fewer),
                              check_knowledge(removed(Gone)),
                              forall(member(Id-recovery_rule, Gone), forget_recovery_rule(Id)),
                              retractall(current_version(_)),
                              assertz(current_version(Version)) )),
                Error = none ),
              error(Formal, Context),
              ( message_text(removal_refused(Origin, error(Formal, Context)), Message),
                Error = error(clash, Message) ))
    ).

add_clause(Origin, clause(T, VNs, Written), Id) :-
    check_clause(clause(T, VNs, Written)),
    rule_kind(T, Kind),
    new_id(Id),
    stored_clause(T, VNs, Origin, Id, Stored, Name),
    assertz(kb_rules:Stored, Ref),
    get_time(Now),
    assertz(rule_record(Id, Kind, Name, Origin, Now)),
    assertz(rule_clause(Id, Ref)),
    assertz(rule_text(Id, Written)),
    (   Origin == builtin -> true ; assertz(user_rule(Id)) ).

stored_clause(recovery_rule(Name, Rule), VNs, _, _, recovery_rule(Name, Rule, VNs), Name) :- !.
stored_clause(sensor_rule(Name, Rule), VNs, _, _, sensor_rule(Name, Rule, VNs), Name) :- !.
stored_clause((Head :- Body), _, Origin, Id, (Head :- Stored), Name) :- !,
    checked_body(Body, Compiled),
    (   Origin == builtin
    ->  Stored = Compiled
    ;   % (a disjunction, not if-then-else: a cut in the body still cuts the clause;
        % the meter's words are named as kb_vocabulary's, where the rule words are)
        Stored = ( kb_vocabulary:enter_user_rule(Id, Outer),
                   (   Compiled, kb_vocabulary:leave_user_rule(Outer)
                   ;   kb_vocabulary:failed_user_rule(Outer)
                   ) )
    ),
    clause_name(Head, Name).
stored_clause(Head, _, _, _, Head, Name) :-
    clause_name(Head, Name).

clause_name(Head, Name) :-
    functor(Head, F, _),
    arg(1, Head, First),
    (   callable(First)
    ->  functor(First, FN, FA),
        format(atom(Name), "~w ~w/~w", [F, FN, FA])
    ;   format(atom(Name), "~w ~q", [F, First])
    ).

% A flag, not a clause: ids are taken outside the transaction that adds a
% text, so two texts added at once never share one.
new_id(Id) :-
    flag(kb_rule_id, N0, N0 + 1),
    N is N0 + 1,
    format(atom(Id), "r~d", [N]).

%!  remove_rules(+Id) is semidet.
%
%   Removes the added clause recorded as Id; fails if there is none (the
%   built-in knowledge cannot be removed). Use remove_origin/3 to remove
%   a text with the checks of the whole.
remove_rules(Id) :-
    rule_record(Id, _, _, Origin, _),
    Origin \== builtin,
    retract(rule_record(Id, _, _, _, _)),
    retractall(rule_key(_, _, Id)),
    retractall(rule_text(Id, _)),
    retractall(user_rule(Id)),
    forall(retract(rule_clause(Id, Ref)), erase(Ref)).

%!  instruction_rule(+Instruction, -Id) is semidet.
%
%   Id is a clause of the text that defines Instruction (its syntax and
%   semantics; one text defines them all).
instruction_rule(I, Id) :-
    callable(I),
    functor(I, F, A),
    rule_key(instruction(F/A), _, Id), !.
